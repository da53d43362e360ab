"""
SB3's own tests, run with :class:`sb3_ddpg_ext.DDPG` in the place of ``stable_baselines3.DDPG`` (issue 28): the
drop-in's check that every DDPG test of the installed SB3 release passes with our class.

The files beside this one are SB3 2.9.2's, unchanged (see ``README.rst`` here). While pytest imports one of them,
``stable_baselines3.DDPG`` is our class, so that the module's ``from stable_baselines3 import DDPG`` (and with it its
``model_class`` parametrisations) names ours; it is SB3's again right after, so that the rest of the suite, which
compares SB3's DDPG with ours (``tests/test_dropin.py``), still gets SB3's. Only the cases parametrised with DDPG
run; the others (SB3's other algorithms, which we do not change) are deselected.
"""

from pathlib import Path

import pytest
import stable_baselines3

import sb3_ddpg_ext

HERE = Path(__file__).parent
#: The SB3 release these files come from: with another installed (tox's oldest-SB3 environment), they are not that
#: release's tests (and may not import), so they are not collected
SB3_VERSION = "2.9.2"
if stable_baselines3.__version__ != SB3_VERSION:
    collect_ignore_glob = ["test_*.py"]


def _ours(path: Path) -> bool:
    return path.parent == HERE and path.name.startswith("test_")


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    """Import SB3's test modules with ``stable_baselines3.DDPG`` pointing at ours (and only while importing them)."""
    if not (isinstance(collector, pytest.Module) and _ours(collector.path)):
        return (yield)
    theirs = stable_baselines3.DDPG
    stable_baselines3.DDPG = sb3_ddpg_ext.DDPG
    try:
        return (yield)
    finally:
        stable_baselines3.DDPG = theirs


def pytest_collection_modifyitems(config, items):
    """Keep SB3's cases parametrised with our DDPG (the swap above put it there); none takes 10 s here."""
    deselected = []
    for item in list(items):
        if not _ours(item.path):
            continue
        params = getattr(getattr(item, "callspec", None), "params", {})
        if not any(value is sb3_ddpg_ext.DDPG for value in params.values()):
            deselected.append(item)
            items.remove(item)
    if deselected:
        config.hook.pytest_deselected(items=deselected)
