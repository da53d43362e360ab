"""
:class:`ZooDDPG`: :class:`sb3_ddpg_ext.DDPG` as the RL Zoo builds and loads it (registered as ``ddpg_ext``), reading
what the Zoo passes on from a YAML file (schedule strings, SB3's noise objects).
"""

from typing import Any, ClassVar

from sb3_ddpg_ext.config import HyperparamsError
from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.noise import OUNoise, from_sb3_noise
from sb3_ddpg_ext.schedules import parse_schedule

__all__ = ["ZooDDPG"]

_SCHEDULE_KEYS = ("actor_learning_rate", "critic_learning_rate", "noise_schedule")


def _zoo_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Read the keys of ours that the Zoo passes on as written: schedule strings, and its SB3 noise objects."""
    kwargs = dict(kwargs)
    if "noise_type" in kwargs and kwargs["noise_type"] is None:
        # A trial reloaded from a study without noise: the Zoo passes noise_type=None (and noise_std) on
        kwargs.pop("noise_type")
        kwargs.pop("noise_std", None)
    for key in _SCHEDULE_KEYS:
        if isinstance(kwargs.get(key), str):
            try:
                kwargs[key] = parse_schedule(kwargs[key])
            except ValueError as error:
                raise HyperparamsError(str(error), key=key) from None
    theta = kwargs.pop("noise_theta", None)  # ours: the Zoo does not know it and passes it on
    if "action_noise" in kwargs:
        # The Zoo builds SB3's noise from noise_type/noise_std: ours has the same parameters, and a scale the
        # schedule sets, and is seeded from the model's seed by the build path's rule
        # (sb3_ddpg_ext.common.seeding.Seeds)
        kwargs["action_noise"] = from_sb3_noise(kwargs["action_noise"])
    if theta is not None:
        noise = kwargs.get("action_noise")
        if not isinstance(noise, OUNoise):
            raise HyperparamsError(
                "is the Ornstein-Uhlenbeck noise's theta: give noise_type 'ornstein-uhlenbeck'", key="noise_theta"
            )
        kwargs["action_noise"] = OUNoise(noise.mean, noise.sigma, theta=theta, dt=noise.dt, n_envs=noise.n_envs)
    return kwargs


class ZooDDPG(DDPG):
    """
    :class:`sb3_ddpg_ext.DDPG` as the Zoo builds and loads it (registered as ``ddpg_ext``).

    Identical to ``DDPG`` (a model it saves is read by ``DDPG.load``), except that its constructor and ``load`` take
    what the Zoo passes on from a YAML file: schedule strings such as ``"lin_1e-3"`` for ``actor_learning_rate``,
    ``critic_learning_rate`` and ``noise_schedule``, and SB3's ``NormalActionNoise``/``OrnsteinUhlenbeckActionNoise``
    (built by the Zoo from ``noise_type``/``noise_std``), which become the package's ``GaussianNoise``/``OUNoise``
    with the same parameters, so that ``noise_schedule`` applies and the noise is seeded from the model's seed.
    """

    #: Let :meth:`load` unpickle (``--unsafe-pickle``); False: it loads weights-only
    unsafe_pickle: ClassVar[bool] = False

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **_zoo_kwargs(kwargs))

    @classmethod
    def load(  # type: ignore[override]
        cls,
        path: Any,
        env: Any = None,
        device: Any = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        weights_only: bool | None = None,
        **kwargs: Any,
    ) -> "ZooDDPG":
        """
        ``DDPG.load``, with the Zoo's keyword arguments read as the constructor reads them (schedule strings), and
        **weights-only by default**: the Zoo's ``enjoy`` and ``train --trained-agent`` rebuild the model from the
        file's manifest and never unpickle it (``DDPG.load(..., weights_only=True)``), unless ``python -m
        sb3_ddpg_ext.zoo ... --unsafe-pickle`` was given (it sets :attr:`unsafe_pickle`).

        ``noise_schedule`` and ``param_noise`` (the Zoo's ``--trained-agent`` passes the YAML's values) reach the
        exploration controller through ``DDPG.load`` itself, exactly as for a plain ``DDPG.load`` call.

        :param weights_only: None (default): weights-only unless :attr:`unsafe_pickle` is set
        """
        if weights_only is None:
            weights_only = not cls.unsafe_pickle
        model = super().load(
            path,
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            weights_only=weights_only,
            **_zoo_kwargs(kwargs),
        )
        return model  # type: ignore[return-value]
