"""The report: the paper's table, paired statistics, comparisons and figures from the rows."""
