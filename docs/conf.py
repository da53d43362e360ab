"""Sphinx configuration for sb3-ddpg-ext."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

from sb3_ddpg_ext.version import __version__

project = "sb3-ddpg-ext"
author = "sb3-ddpg-ext developers"
release = __version__
version = __version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.viewcode", "sphinx.ext.intersphinx"]
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "description"
# Heavy optional dependencies are not needed to render the API pages.
autodoc_mock_imports = ["rl_zoo3", "optuna", "gymnasium_robotics", "mujoco"]
intersphinx_mapping: dict[str, tuple[str, None]] = {}
nitpicky = False
suppress_warnings = ["autodoc.import_object"]
exclude_patterns = ["_build"]
html_theme = "sphinx_rtd_theme"
