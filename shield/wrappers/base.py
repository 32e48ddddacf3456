"""What every CRI wrapper shares: config resolution, the shared per-tick state, the safe-RL costs.

They are thin: each reads the one assessment of the current step from a shared
:class:`CRIState` (the innermost CRI wrapper owns it and refreshes it after every env step or
reset), so stacking them computes the CRI once per step.

Configuration: every wrapper takes ``config=`` (a :class:`~shield.wrappers.config.ShieldConfig`, a YAML
path such as ``configs/shield.yaml``, or a mapping with the YAML's sections ``cri`` /
``shield`` / ``reward``) and ``cri_params=`` as a :class:`~shield.cri.params.CRIParams` or a plain
mapping of its fields (see :func:`shield.wrappers.config.resolve_config`). A wrapper stacked on another
CRI wrapper without ``config`` or ``cri_params`` uses the inner one's CRI parameters; given
ones must agree with them. The constructor arguments are recorded
(``gymnasium.utils.RecordConstructorArgs``), so ``gym.make(env.spec)`` rebuilds a stack.

Safe-RL costs (Safety-Gymnasium / OmniSafe convention), written by the innermost CRI wrapper
of a stack once per step, never over a key the env already wrote:

* ``info["cost"]``: CRI_final of the state reached by the step (the post-step state, the one
  ``CRIReward`` shapes with) [-], in [0, ``CRIParams.cri_final_bound``] (2.13 with the
  defaults; a single risky object gives at most 1).
* ``info["cost_collision"]``: 1.0 on a step that ends in a collision, else 0.0 (the
  indicator convention). Collision: the registered plugin's check
  (:func:`shield.wrappers.defaults.collision_check`; highway-env's reads
  ``env.unwrapped.vehicle.crashed``), else ``info["crashed"]`` (the hook: an env reports its
  collisions there, or writes ``cost_collision`` itself).
* At the end of an episode ``episode_cost`` and ``episode_cost_collision``: the two summed over
  the episode.

Other info keys written by :class:`CRIShield`: ``cri`` (CRI_final of the scene the decision
saw), ``cri_sectors``, ``cri_dominant_sector``, ``cri_mode``, ``shield_intervened`` (the action
or, in some simulation frame, the controls were changed), ``shield_code`` (the binding rule of
the decision tick, a ``RuleCode`` value), ``shield_reason``, ``shield_a_low`` /
``shield_a_high`` (the decision tick's envelope [m/s^2]), ``shield_intervention`` (``none``,
``safety`` when a safety rule -- floor, yield or clear, lane refusal, sight -- set the bound
that changed the controls, else ``comfort``: caps, jerk bound, steering), ``shield_frames_bounded``,
``shield_codes_step`` (every rule code of the step's ticks), ``shield_a_high_min`` (the lowest
upper bound of the step's ticks), ``action_original``, ``action_applied``, and at the end of an episode
``cri_mean``, ``cri_max``, ``intervention_rate`` (split into ``safety_intervention_rate`` and
``comfort_intervention_rate``), ``mode_share_<mode>``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import gymnasium as gym

from shield.cri.params import CRIParams
from shield.filter.contracts import SceneProvider
from shield.filter.params import ShieldParams
from shield.wrappers import defaults
from shield.wrappers.chain import find_wrapper
from shield.wrappers.config import RewardParams, ShieldConfig, resolve_config
from shield.wrappers.episode import EpisodeStats
from shield.wrappers.state import CRIState

ConfigLike = ShieldConfig | str | os.PathLike | Mapping[str, Any] | None
CRIParamsLike = CRIParams | Mapping[str, Any] | None


def _default_provider() -> SceneProvider:
    return defaults.get().provider


def _default_actions():
    return defaults.get().actions()


class _CRIWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Resolves the config, finds or creates the shared :class:`CRIState`, writes the costs.

    Subclasses record their constructor arguments first, then call this ``__init__``. The
    resolved settings are in ``self.config`` (a :class:`ShieldConfig` whose ``cri`` section is
    the shared state's parameters).
    """

    def __init__(
        self,
        env: gym.Env,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        *,
        config: ConfigLike = None,
        shield_params: ShieldParams | Mapping[str, Any] | None = None,
        reward_params: RewardParams | Mapping[str, Any] | None = None,
    ) -> None:
        if not isinstance(env, gym.Env):
            raise TypeError(f"expected a gymnasium.Env, got {type(env).__name__}")
        if scene_provider is not None and not callable(scene_provider):
            raise TypeError(f"scene_provider must be callable env -> Scene, got {scene_provider!r}")
        cfg = resolve_config(
            config, cri_params=cri_params, shield_params=shield_params, reward_params=reward_params
        )
        explicit_cri = config is not None or cri_params is not None
        inner = _find_state(env)
        super().__init__(env)
        if inner is not None:
            if scene_provider is not None and scene_provider is not inner.provider:
                raise ValueError("stacked CRI wrappers must share one scene provider")
            if explicit_cri and cfg.cri != inner.params:
                raise ValueError("stacked CRI wrappers must share one CRIParams")
            self.cri_state, self._owner = inner, False
        else:
            self.cri_state = CRIState(scene_provider or _default_provider(), cfg.cri)
            self._owner = True
        self.config = replace(cfg, cri=self.cri_state.params)
        self._collision = defaults.collision_check()
        self._costs = EpisodeStats()  # the safe-RL cost sums (the owner's)

    def _inner_step(self, action):
        out = self.env.step(action)
        if self._owner:
            self.cri_state.invalidate()
        return out

    def _inner_reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        if self._owner:
            self.cri_state.reset()  # the track memory too, before any wrapper reads the new episode
            self._costs = EpisodeStats()
        return out

    def _collided(self, info: Mapping[str, Any]) -> bool:
        """Whether the step just taken ended in a collision.

        The registered plugin's check (:func:`shield.wrappers.defaults.collision_check`; the
        highway-env plugin reads the ego's ``crashed``), else ``info["crashed"]``.
        """
        return self._collision(self.env, info)

    def _write_safety_info(self, info: dict, done: bool) -> None:
        """Write the safe-RL costs of the step just taken into ``info`` (in place).

        Only the innermost CRI wrapper (the state's owner) writes, so each is written once per
        step; an existing key is never overwritten. Call it after the env step, with ``info``
        already copied to a dict.

        Args:
            info: The step's info dict.
            done: Whether the episode ended (terminated or truncated) with this step.
        """
        if not self._owner:
            return
        _, a = self.cri_state.get(self.env)
        _put(info, "cost", float(a.cri))
        _put(info, "cost_collision", 1.0 if self._collided(info) else 0.0)
        self._costs.add_costs(info["cost"], info["cost_collision"])
        if done:
            for k, v in self._costs.costs().items():
                _put(info, k, v)


def _find_state(env: gym.Env) -> CRIState | None:
    w = find_wrapper(env, _CRIWrapper)
    return None if w is None else w.cri_state


def _put(info: dict, key: str, value: Any) -> None:
    if key not in info:
        info[key] = value
