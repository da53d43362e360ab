"""
The package's error classes, at the bottom of its import graph: this module imports nothing from the package, so
that every other module can raise them.
"""

import os

__all__ = ["HyperparamsError"]


class HyperparamsError(ValueError):
    """
    A hyperparameter file, entry or value that cannot be used; the message names the file, the entry and the key.

    :param message: what is wrong
    :param file: the file (or another source, such as ``"preset 'td3'"`` or ``"command line"``)
    :param entry: the entry of the file (an env id or ``default``)
    :param key: the key within the entry
    """

    def __init__(
        self,
        message: str,
        file: "str | os.PathLike[str] | None" = None,
        entry: str | None = None,
        key: str | None = None,
    ):
        self.message = message
        self.file = None if file is None else str(file)
        self.entry = entry
        self.key = key
        where = []
        if self.file is not None:
            where.append(self.file)
        if entry is not None:
            where.append(f"entry '{entry}'")
        if key is not None:
            where.append(f"key '{key}'")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


class NonFiniteError(FloatingPointError):
    """
    Training met a value that is not finite (NaN or infinity): a loss, a Q-value, a weight, an observation or a
    reward. The message names the quantity, the update number and the env step.

    :param quantity: what was not finite (``"critic loss"``, ``"reward of env 0"``, ``"weights of critic.q_net.0"``...)
    :param value: the value met
    :param n_updates: gradient updates done when it was met
    :param num_timesteps: env steps done when it was met
    """

    def __init__(self, quantity: str, value: object, n_updates: int, num_timesteps: int):
        self.quantity = quantity
        self.value = value
        self.n_updates = n_updates
        self.num_timesteps = num_timesteps
        super().__init__(
            f"{quantity} is {value} at update {n_updates} (env step {num_timesteps}); training stopped. Lower the "
            "learning rates, clip gradients (max_grad_norm) or check the env; check_finite=False turns this check off"
        )
