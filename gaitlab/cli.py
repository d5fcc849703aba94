"""The ``gaitlab`` command.

    gaitlab [OVERRIDES...]        run an optimisation (Hydra: gait=osc budget=50 seed=3, -m for sweeps)
    gaitlab plugins               list every installed plugin

Errors the user can fix print one line and exit 2; set GAITLAB_TRACEBACK=1 for the full traceback.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from gaitlab.errors import GaitlabError

TRACEBACK_ENV = "GAITLAB_TRACEBACK"
INTERRUPTED = 130

# Hydra flags that ask for information or change where configs come from: left to Hydra alone.
_HYDRA_OWN_FLAGS = {"-h", "--help", "--hydra-help", "-c", "--cfg", "-i", "--info", "-sc", "--shell-completion",
                    "-cp", "--config-path", "-cn", "--config-name", "-cd", "--config-dir", "--resolve",
                    "--experimental-rerun", "-p", "--package"}
_MULTIRUN_FLAGS = {"-m", "--multirun"}


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``gaitlab`` console script."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        code = _dispatch(argv)
    except GaitlabError as exc:
        code = _report(exc)
    except KeyboardInterrupt:
        print("gaitlab: stopped by Ctrl-C; every finished trial is in the run's trials.mcap", file=sys.stderr)
        code = INTERRUPTED
    sys.exit(code)


def _dispatch(argv: list[str]) -> int:
    if argv[:1] == ["plugins"]:
        return _plugins()
    return _run(argv)


def _report(exc: GaitlabError) -> int:
    if os.environ.get(TRACEBACK_ENV):
        raise exc
    print(f"gaitlab: error: {exc}", file=sys.stderr)
    return exc.exit_code


def _plugins() -> int:
    from gaitlab.console import plugins_table
    from gaitlab.registry import Registry

    print(plugins_table(Registry.load()))
    return 0


def _run(argv: list[str]) -> int:
    import hydra

    from gaitlab import composition
    from gaitlab.registry import Registry

    registry = Registry.load()
    registry.warn_failures()
    composition.store_schemas(registry)
    if not any(arg.split("=")[0] in _HYDRA_OWN_FLAGS for arg in argv):
        composition.check_overrides([a for a in argv if a not in _MULTIRUN_FLAGS], registry)
    task = hydra.main(version_base=None, config_path=f"pkg://{composition.CONFIG_MODULE}",
                      config_name=composition.CONFIG_NAME)(lambda cfg: _task(cfg, registry))
    sys.argv = [sys.argv[0], *argv]
    task()
    return 0


def _task(cfg, registry) -> None:  # type: ignore[no-untyped-def]
    """One Hydra job: a whole optimisation run in the job's output folder."""
    from hydra.core.hydra_config import HydraConfig

    from gaitlab import console, runner

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        summary = runner.run(cfg, registry, out_dir, progress=console.progress_line if cfg.live else None)
    except GaitlabError as exc:
        sys.exit(_report(exc))  # inside Hydra: exit here, or Hydra prints its own traceback
    print(console.summary_text(summary), flush=True)


if __name__ == "__main__":
    main()
