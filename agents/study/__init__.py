"""The study: conditions x the scenario suite -> one row per episode, resumable run folders."""
