"""The set-up a newcomer follows: the README's two commands are the ones CI runs, and their pins are right."""

import configparser
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    return [line.strip() for block in blocks for line in block.splitlines() if line.strip().startswith("python3.11")]


def test_readme_has_the_two_quickstart_commands_and_ci_runs_them():
    commands = readme_commands()
    assert len(commands) == 2
    install_and_train, install_and_test = commands
    assert "sb3-ddpg-ext train --env Pendulum-v1" in install_and_train
    assert "pytest" in install_and_test
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert install_and_train in ci_lines and install_and_test in ci_lines
    for command in commands:
        assert "-c constraints/cpu.txt" in command  # never a CUDA build of torch on our machines


def test_constraints_pin_the_cpu_torch():
    pins = [line for line in (ROOT / "constraints" / "cpu.txt").read_text().splitlines() if line.startswith("torch")]
    assert len(pins) == 1 and pins[0].endswith("+cpu")


def test_main_job_dependencies_are_in_the_base_install():
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg")
    requires = [r.strip() for r in config["options"]["install_requires"].splitlines() if r.strip()]
    names = {re.split(r"[<>=\[ ]", r)[0].lower() for r in requires if not r.startswith("#")}
    # the train command logs to TensorBoard and shows a rich progress bar; it must not need the test extras
    assert {"stable-baselines3", "torch", "gymnasium", "tensorboard", "rich", "tqdm", "pyyaml"} <= names
