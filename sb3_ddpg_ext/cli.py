"""The ``sb3-ddpg-ext`` command: a thin layer over the package's functions, with no logic of its own."""

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure

from sb3_ddpg_ext.ddpg import DDPG


def _train(args: argparse.Namespace) -> int:
    env_id: str = args.env
    run_dir = Path(args.log_folder) / f"{env_id}_{args.seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    hyperparams: dict[str, Any] = {"policy": "MlpPolicy", "seed": args.seed, "verbose": args.verbose}
    model = DDPG(env=env_id, **hyperparams)
    model.set_logger(configure(str(run_dir), ["stdout", "csv", "tensorboard"] if args.verbose else ["csv", "tensorboard"]))
    model.learn(total_timesteps=args.n_timesteps, progress_bar=not args.no_progress_bar)
    model_path = run_dir / "model.zip"
    model.save(model_path)
    (run_dir / "hyperparams.json").write_text(json.dumps({"env": env_id, **hyperparams}, indent=2, default=str))
    mean, std = evaluate_policy(model, model.get_env(), n_eval_episodes=args.n_eval_episodes, deterministic=True)
    print(f"Saved model to {model_path}")
    print(f"Evaluation over {args.n_eval_episodes} episodes: mean return {mean:.1f} +/- {std:.1f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sb3-ddpg-ext", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train DDPG on an environment, save it and print its evaluation")
    train.add_argument("--env", default="Pendulum-v1", help="Gymnasium environment id (default: Pendulum-v1)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--n-timesteps", type=int, default=20_000)
    train.add_argument("--n-eval-episodes", type=int, default=10)
    train.add_argument("--log-folder", default="logs/ddpg_ext")
    train.add_argument("--verbose", type=int, default=0)
    train.add_argument("--no-progress-bar", action="store_true")
    train.set_defaults(func=_train)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
