"""
The DDPG search space: one definition, used by ``sb3-ddpg-ext tune`` and by the RL Zoo's ``-optimize`` (the sampler
:func:`sb3_ddpg_ext.zoo.sample_ddpg_ext_params` and converter :func:`sb3_ddpg_ext.zoo.convert_ddpg_ext_params`
delegate here). It sits with the entries it varies, below both commands (neither ``tuning`` nor ``zoo`` imports the
other); ``sb3_ddpg_ext.tuning.space``, its path in 0.2.0, is an alias of this module.

A trial's parameters (``trial.params``) are named after the entry keys they set, so that a study, its CSV and its
plots read like a hyperparameter file. :meth:`SearchSpace.to_overrides` turns them into keys of a YAML entry (file
form), which are then checked by the package's reader (``EntryConfig.with_overrides``, the constructor's checks)
before anything trains.

=============================  ======================================  ===============================================
dimension                      default range                           entry key it sets
=============================  ======================================  ===============================================
``actor_learning_rate``        1e-5 .. 3e-3, log                       ``actor_learning_rate``
``critic_learning_rate``       1e-5 .. 3e-3, log                       ``critic_learning_rate``
``tau``                        1e-3 .. 0.08, log                       ``tau``
``gamma``                      0.9, 0.95, 0.98, 0.99, 0.995, 0.999     ``gamma``
``batch_size``                 64, 128, 256, 512                       ``batch_size``
``buffer_size``                1e4, 1e5, 1e6                           ``buffer_size``
``learning_starts``            100, 1000, 10000                        ``learning_starts``
``train_freq``                 1, 2, 4, 8                              ``train_freq``
``gradient_steps``             same as ``train_freq``                  ``gradient_steps``
``net_arch``                   [64, 64], [256, 256], [400, 300]        ``net_arch`` of ``policy_kwargs`` (rest kept)
``critic_weight_decay``        0, 1e-4, 1e-3, 1e-2                     ``critic_weight_decay``
``noise_type``                 normal, ornstein-uhlenbeck              ``noise_type``
``noise_std``                  0.05 .. 0.5                             ``noise_std``
``noise_theta``                0.05 .. 1.0, log (OU noise only)        ``noise_theta``
``noise_schedule``             constant, linear, cosine                ``noise_schedule`` (``lin_1_F``, ``cos_1_F``...)
``noise_floor``                0 .. 0.5 (when the schedule decays)     the ``F`` of ``noise_schedule``
``n_sampled_goal``,            1 .. 5; final, episode, future          ``replay_buffer_kwargs`` (entries with HER only)
``goal_selection_strategy``
=============================  ======================================  ===============================================

**TD3's options** (Fujimoto et al. 2018) are dimensions that are off by default: the default space searches DDPG.
A space file turns one on by naming it, with ``{}`` for the range below or a range of its own
(``n_critics: {}``, ``policy_delay: {choices: [1, 2]}``); ``default_space(td3=True)`` has all four.

=============================  ======================================  ===============================================
``n_critics``                  1, 2                                    ``n_critics`` of ``policy_kwargs`` (rest kept)
``policy_delay``               1, 2, 3                                 ``policy_delay``
``target_policy_noise``        0, 0.1, 0.2, 0.3                        ``target_policy_noise``
``target_noise_clip``          0.3, 0.5, 1.0 (when the noise is > 0)   ``target_noise_clip``
=============================  ======================================  ===============================================

**Colored noise** (Eberhard et al. 2023) is off by default too, so that the default space, and the studies made
with it, stay as they were. A space file naming ``noise_beta`` (``noise_beta: {}``, or a range of its own) adds
``colored`` to ``noise_type``'s choices, unless the file gives those choices itself, which must then include it (or
fix ``noise_type`` to an entry whose noise is colored: then every trial samples ``noise_beta``);
``default_space(colored=True)`` has it. Its sequence length is the env's episode length, as in training.

=============================  ======================================  ===============================================
``noise_beta``                 0 .. 2 (``noise_type`` colored only)    ``noise_beta`` (0 white, 1 pink, 2 red)
=============================  ======================================  ===============================================

Net architectures are stored in a study as strings (``"64x64"``), Optuna's categorical values being scalars.

**Fixed values.** Every dimension above is searched unless the space file marks it ``fixed: true``; a fixed
dimension, like every key that is not a dimension (``n_timesteps``, ``policy``, ``normalize``, ``env_kwargs``...),
keeps the value of the env's entry (or the constructor's default when the entry has none). The entry is the base of
every trial: a trial only replaces the keys of the dimensions it searches.

**The space file** (YAML, read by the package's safe reader, :func:`sb3_ddpg_ext.config.load_hyperparams_file`;
loaded by :func:`sb3_ddpg_ext.tuning.space_file.load_space`) maps dimension names to changes::

    actor_learning_rate: {low: 1.0e-4, high: 1.0e-3}   # narrow (log stays as it was)
    net_arch: {choices: [[32, 32], [64, 64]]}
    learning_starts: {choices: [100]}                  # one value: not searched, but set
    gamma: {fixed: true}                               # the entry's gamma
    max_grad_norm: {low: 0.5, high: 10.0, log: true}   # widen: any key an entry accepts

A dimension is ``{low, high[, log]}`` (numbers; integers for integer keys) or ``{choices: [...]}``; a name that is not
a default dimension adds one for the entry key of that name. Every bound and choice is checked against the entry
when the space is loaded, so a value the constructor would refuse is an error before the search starts.

OU's ``theta`` is searched too (``noise_theta``, 0.05 .. 1.0, log, sampled only when ``noise_type`` is
``ornstein-uhlenbeck``), and written into the best entry under the package's key ``noise_theta``; a trial of another
noise type sets it to None, since an entry's OU theta does not apply to its noise (and likewise ``noise_beta`` and
``noise_horizon`` for a trial whose noise is not colored).
"""

import ast
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from sb3_ddpg_ext.common.constants import NOISE_KEYS
from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.config.entry import EntryConfig
from sb3_ddpg_ext.noise.colored import MAX_BETA

__all__ = [
    "COLORED_DIMENSIONS",
    "DEFAULT_NET_ARCHS",
    "LEARNING_STARTS_FRACTION",
    "Dimension",
    "SearchSpace",
    "default_space",
    "fit_to_budget",
]

#: The default choices of ``net_arch`` (read when :func:`default_space` is called).
DEFAULT_NET_ARCHS: tuple[list[int], ...] = ([64, 64], [256, 256], [400, 300])

#: ``noise_schedule`` kinds and the schedule string of a decay from 1 to the floor ``F``.
SCHEDULE_KINDS = {"constant": None, "linear": "lin", "cosine": "cos", "exponential": "exp"}

INT_KEYS = (
    "batch_size",
    "buffer_size",
    "learning_starts",
    "train_freq",
    "gradient_steps",
    "n_sampled_goal",
    "n_steps",
    "n_critics",
    "policy_delay",
)
HER_DIMENSIONS = ("n_sampled_goal", "goal_selection_strategy")
#: TD3's options: dimensions only when asked for (a space file naming them, or ``default_space(td3=True)``)
TD3_DIMENSIONS = ("n_critics", "policy_delay", "target_policy_noise", "target_noise_clip")
#: Colored noise's dimension: only when asked for (a space file naming it, or ``default_space(colored=True)``), with
#: ``colored`` added to ``noise_type``'s choices
COLORED_DIMENSIONS = ("noise_beta",)
#: The ``noise_type`` that ``noise_beta`` is sampled for
COLORED_NOISE_TYPE = "colored"
#: Dimensions that set a key of ``policy_kwargs`` (the entry's other ``policy_kwargs`` are kept)
POLICY_KWARGS_DIMENSIONS = ("net_arch", "n_critics")
NOT_SEARCHABLE = {
    "n_timesteps": "the budget is --n-timesteps",
    "ou_theta": "it is called noise_theta (the entry's key for the Ornstein-Uhlenbeck noise's theta)",
    "policy": "the policy is the entry's",
    "policy_kwargs": "search net_arch or n_critics instead (the entry's other policy_kwargs are kept)",
    "replay_buffer_kwargs": "search n_sampled_goal and goal_selection_strategy instead",
}
SPEC_KEYS = ("low", "high", "log", "choices", "fixed")
_ARCH = re.compile(r"^[1-9][0-9]{0,5}(x[1-9][0-9]{0,5}){0,7}$")


def arch_name(value: Any) -> str:
    """``[64, 64]`` as ``"64x64"``."""
    if not (isinstance(value, list) and value and all(type(v) is int and 0 < v < 1_000_000 for v in value)):
        raise ValueError(f"a net_arch choice is a list of positive integers such as [64, 64], got {value!r}")
    return "x".join(str(v) for v in value)


def _arch(name: Any) -> list[int]:
    """``"64x64"`` as ``[64, 64]``; anything else is refused."""
    if not (isinstance(name, str) and _ARCH.match(name)):
        raise ValueError(f"expected a network such as '64x64', got {name!r}")
    return [int(v) for v in name.split("x")]


@dataclass(frozen=True)
class Dimension:
    """
    One searched hyperparameter.

    :param name: the parameter's name in the study (an entry key, or ``net_arch``/``noise_schedule``/``noise_floor``)
    :param kind: ``"float"``, ``"int"``, ``"categorical"`` or ``"same"`` (takes the value of ``same_as``)
    :param low: lower bound (numeric kinds)
    :param high: upper bound (numeric kinds)
    :param log: sample on a log scale
    :param choices: the values (categorical), as stored in the study
    :param same_as: the dimension whose value this one copies (kind ``"same"``)
    :param when: sampled only when the dimension ``when[0]`` has one of the values ``when[1]``
    """

    name: str
    kind: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple[Any, ...] = ()
    same_as: str | None = None
    when: tuple[str, tuple[Any, ...]] | None = None

    def suggest(self, trial: Any) -> Any:
        """:return: the value ``trial`` samples for this dimension"""
        if self.kind == "float":
            return trial.suggest_float(self.name, self.low, self.high, log=self.log)
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.low or 0), int(self.high or 0), log=self.log)
        return trial.suggest_categorical(self.name, list(self.choices))

    def check_value(self, value: Any) -> None:
        """
        Check a stored value's type (a study's parameters come from a database that anyone may write to).

        :raises ValueError: for a value this dimension cannot have
        """
        if self.kind == "categorical":
            if not any(type(value) is type(choice) and value == choice for choice in self.choices):
                raise ValueError(f"{value!r} is not one of the choices {list(self.choices)}")
            if self.name == "net_arch":
                _arch(value)
        elif self.kind == "int":
            if type(value) is not int:
                raise ValueError(f"expected an integer, got {value!r}")
        elif self.kind == "float":
            if type(value) not in (int, float) or value != value:
                raise ValueError(f"expected a number, got {value!r}")

    def describe(self) -> dict[str, Any]:
        """:return: the dimension as plain data (stored with the study, to compare spaces on resume)"""
        out: dict[str, Any] = {"kind": self.kind}
        if self.kind in ("float", "int"):
            out.update(low=self.low, high=self.high, log=self.log)
        elif self.kind == "categorical":
            out["choices"] = list(self.choices)
        else:
            out["same_as"] = self.same_as
        if self.when is not None:
            out["when"] = {self.when[0]: list(self.when[1])}
        return out

    @property
    def largest(self) -> Any:
        """The largest value (numeric kinds and numeric choices), or None."""
        if self.kind in ("float", "int"):
            return self.high
        numbers = [c for c in self.choices if type(c) in (int, float)]
        return max(numbers) if numbers and len(numbers) == len(self.choices) else None


def default_dimensions() -> list[Dimension]:
    decaying = tuple(kind for kind in SCHEDULE_KINDS if kind != "constant")
    return [
        Dimension("actor_learning_rate", "float", 1e-5, 3e-3, log=True),
        Dimension("critic_learning_rate", "float", 1e-5, 3e-3, log=True),
        Dimension("tau", "float", 1e-3, 0.08, log=True),
        Dimension("gamma", "categorical", choices=(0.9, 0.95, 0.98, 0.99, 0.995, 0.999)),
        Dimension("batch_size", "categorical", choices=(64, 128, 256, 512)),
        Dimension("buffer_size", "categorical", choices=(10_000, 100_000, 1_000_000)),
        Dimension("learning_starts", "categorical", choices=(100, 1000, 10_000)),
        Dimension("train_freq", "categorical", choices=(1, 2, 4, 8)),
        Dimension("gradient_steps", "same", same_as="train_freq"),
        Dimension("net_arch", "categorical", choices=tuple(arch_name(list(a)) for a in DEFAULT_NET_ARCHS)),
        Dimension("critic_weight_decay", "categorical", choices=(0.0, 1e-4, 1e-3, 1e-2)),
        Dimension("noise_type", "categorical", choices=("normal", "ornstein-uhlenbeck")),
        Dimension("noise_std", "float", 0.05, 0.5),
        Dimension("noise_theta", "float", 0.05, 1.0, log=True, when=("noise_type", ("ornstein-uhlenbeck",))),
        Dimension("noise_beta", "float", 0.0, MAX_BETA, when=("noise_type", (COLORED_NOISE_TYPE,))),
        Dimension("noise_schedule", "categorical", choices=("constant", "linear", "cosine")),
        Dimension("noise_floor", "float", 0.0, 0.5, when=("noise_schedule", decaying)),
        Dimension("n_sampled_goal", "int", 1, 5),
        Dimension("goal_selection_strategy", "categorical", choices=("final", "episode", "future")),
        Dimension("n_critics", "categorical", choices=(1, 2)),
        Dimension("policy_delay", "categorical", choices=(1, 2, 3)),
        Dimension("target_policy_noise", "categorical", choices=(0.0, 0.1, 0.2, 0.3)),
        Dimension(
            "target_noise_clip", "categorical", choices=(0.3, 0.5, 1.0), when=("target_policy_noise", (0.1, 0.2, 0.3))
        ),
    ]


def _merge_kwargs(base: Any, updates: Mapping[str, Any], key: str) -> Any:
    """
    An entry's ``policy_kwargs``/``replay_buffer_kwargs`` (a mapping or a ``"dict(...)"`` string) with some keys
    replaced, in the same form. The string is rewritten through ``ast``, never evaluated (the reader checks it next).
    """
    if base is None:
        return dict(updates)
    if isinstance(base, Mapping):
        return {**base, **updates}
    if isinstance(base, str):
        try:
            node = ast.parse(base.strip(), mode="eval").body
        except SyntaxError:
            node = None
        new_values = {name: ast.parse(repr(value), mode="eval").body for name, value in updates.items()}
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
            keywords = [k for k in node.keywords if k.arg not in new_values]
            node.keywords = keywords + [ast.keyword(arg=name, value=value) for name, value in new_values.items()]
            return ast.unparse(node)
        if isinstance(node, ast.Dict):
            pairs = [
                (k, v)
                for k, v in zip(node.keys, node.values)
                if not (isinstance(k, ast.Constant) and k.value in new_values)
            ]
            pairs += [(ast.Constant(name), value) for name, value in new_values.items()]
            return ast.unparse(ast.Dict(keys=[k for k, _ in pairs], values=[v for _, v in pairs]))
    raise HyperparamsError(f"cannot set {sorted(updates)} in {base!r}: write it as a mapping or dict(...)", key=key)


@dataclass(frozen=True)
class SearchSpace:
    """
    The dimensions searched, in the order they are sampled, and those fixed to the entry's values.

    :param dimensions: the searched dimensions
    :param fixed: the default dimensions not searched (their keys keep the entry's values)
    :param source: the space file, or None for the default space
    """

    dimensions: tuple[Dimension, ...]
    fixed: tuple[str, ...] = ()
    source: str | None = None
    _by_name: dict[str, Dimension] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._by_name.update({d.name: d for d in self.dimensions})

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> Dimension:
        return self._by_name[name]

    @property
    def names(self) -> list[str]:
        """The searched dimensions' names."""
        return [d.name for d in self.dimensions]

    def describe(self) -> dict[str, Any]:
        """:return: the space as plain data (stored with a study; a resumed study must have the same)"""
        return {"dimensions": {d.name: d.describe() for d in self.dimensions}, "fixed": sorted(self.fixed)}

    def suggest(self, trial: Any) -> dict[str, Any]:
        """
        Sample every dimension (a conditional one only when its condition holds).

        :param trial: the Optuna trial
        :return: the sampled parameters (``trial.params``)
        """
        values: dict[str, Any] = {}
        for dim in self.dimensions:
            if dim.kind == "same" or (dim.when is not None and values.get(dim.when[0]) not in dim.when[1]):
                continue
            values[dim.name] = dim.suggest(trial)
        return values

    def check_params(self, params: Mapping[str, Any]) -> None:
        """
        Check the names and types of stored parameters.

        :raises HyperparamsError: naming the parameter, for a name that is not a dimension or a value it cannot have
        """
        for name, value in params.items():
            if name not in self._by_name or self._by_name[name].kind == "same":
                raise HyperparamsError(
                    f"{value!r} is not a parameter of the search space (its dimensions: {', '.join(self.names)})",
                    key=name,
                )
            try:
                self._by_name[name].check_value(value)
            except ValueError as error:
                raise HyperparamsError(str(error), key=name) from None

    def to_overrides(self, params: Mapping[str, Any], base: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """
        A trial's parameters as keys of a YAML entry (file form): what replaces the entry's keys.

        :param params: the trial's parameters (checked by :meth:`check_params` first)
        :param base: the entry the trial starts from (its ``policy_kwargs`` and ``replay_buffer_kwargs`` are kept,
            with ``net_arch`` and HER's keys replaced); None: those keys hold the searched values only
        :return: the entry keys and their values (None removes a key: a constant noise schedule)
        """
        self.check_params(params)
        base = {} if base is None else base
        out: dict[str, Any] = {}
        her: dict[str, Any] = {}
        policy: dict[str, Any] = {}
        for name, value in params.items():
            if name in POLICY_KWARGS_DIMENSIONS:
                policy[name] = _arch(value) if name == "net_arch" else value
            elif name == "noise_schedule":
                prefix = SCHEDULE_KINDS[value]
                floor = params.get("noise_floor", 0.0)
                out["noise_schedule"] = None if prefix is None else f"{prefix}_1_{floor!r}"
            elif name == "noise_floor":
                continue  # part of noise_schedule
            elif name in HER_DIMENSIONS:
                her[name] = value
            else:
                out[name] = value
        if out.get("noise_type") is not None:
            # An entry's OU theta does not apply to another noise, nor colored noise's keys to a noise not colored:
            # removed where the entry or the space has them
            for key, kinds in NOISE_KEYS.items():
                if out["noise_type"] not in kinds and key not in params and (key in self or base.get(key) is not None):
                    out[key] = None
        if policy:
            out["policy_kwargs"] = _merge_kwargs(base.get("policy_kwargs"), policy, "policy_kwargs")
        if her:
            out["replay_buffer_kwargs"] = _merge_kwargs(base.get("replay_buffer_kwargs"), her, "replay_buffer_kwargs")
        for dim in self.dimensions:
            if dim.kind == "same" and dim.same_as in out:
                out[dim.name] = out[dim.same_as]
        return out

    def largest(self, name: str) -> Any:
        """:return: the largest value a numeric dimension can take, or None (not searched, or not numeric)"""
        return self._by_name[name].largest if name in self._by_name else None


def uses_her(config: EntryConfig | None) -> bool:
    buffer = None if config is None else config.model_kwargs.get("replay_buffer_class")
    return buffer is not None and buffer.__name__ == "HerReplayBuffer"


def with_colored_noise(dimension: Dimension) -> Dimension:
    """:return: ``noise_type``'s dimension with ``colored`` among its choices"""
    if COLORED_NOISE_TYPE in dimension.choices:
        return dimension
    return Dimension(
        dimension.name, "categorical", choices=(*dimension.choices, COLORED_NOISE_TYPE), when=dimension.when
    )


def default_space(her: bool = False, td3: bool = False, colored: bool = False) -> SearchSpace:
    """
    :param her: include HER's dimensions (``n_sampled_goal``, ``goal_selection_strategy``)
    :param td3: include TD3's options (:data:`TD3_DIMENSIONS`)
    :param colored: include colored noise: ``colored`` among ``noise_type``'s choices, and ``noise_beta``
    :return: the default DDPG search space
    """
    dims = [
        with_colored_noise(d) if colored and d.name == "noise_type" else d
        for d in default_dimensions()
        if (her or d.name not in HER_DIMENSIONS)
        and (td3 or d.name not in TD3_DIMENSIONS)
        and (colored or d.name not in COLORED_DIMENSIONS)
    ]
    return SearchSpace(tuple(dims))


#: The default space's ``learning_starts`` choices are kept up to this fraction of the budget
LEARNING_STARTS_FRACTION = 0.2


def fit_to_budget(space: SearchSpace, n_timesteps: int, eval_freq: int) -> tuple[SearchSpace, list[str]]:
    """
    Fit the default space's budget-bound dimensions to a budget (a space file's dimensions are the user's choice and
    are left alone by the caller):

    * ``learning_starts``: the choices up to :data:`LEARNING_STARTS_FRACTION` of ``n_timesteps`` (and below the last
      evaluation step), so that every trial trains for most of its budget and is evaluated after it has trained; when
      none is left, one choice, a tenth of the budget;
    * ``buffer_size``: the choices below ``n_timesteps`` and the smallest one at or above it (buffers that hold the
      whole run are the same buffer).

    :param space: the space
    :param n_timesteps: the budget of a trial
    :param eval_freq: steps between evaluations
    :return: the fitted space and one line per dimension changed
    """
    dims = list(space.dimensions)
    notes: list[str] = []
    for index, dim in enumerate(dims):
        if dim.kind != "categorical" or dim.largest is None:
            continue
        choices = list(dim.choices)
        if dim.name == "learning_starts":
            limit = min(LEARNING_STARTS_FRACTION * n_timesteps, n_timesteps - eval_freq)
            kept = [c for c in choices if c <= limit] or [max(1, n_timesteps // 10)]
            why = f"at most {LEARNING_STARTS_FRACTION:.0%} of the budget, so that trials train and are evaluated"
        elif dim.name == "buffer_size":
            above = [c for c in choices if c >= n_timesteps]
            kept = [c for c in choices if c < n_timesteps] + ([min(above)] if above else [])
            why = "buffers that hold the whole run are one choice"
        else:
            continue
        if kept != choices:
            dims[index] = Dimension(dim.name, "categorical", choices=tuple(kept), when=dim.when)
            notes.append(
                f"search space fitted to --n-timesteps {n_timesteps}: {dim.name} choices {choices} -> {kept} ({why})"
            )
    if not notes:
        return space, notes
    return SearchSpace(tuple(dims), space.fixed, space.source), notes
