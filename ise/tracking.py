"""MLflow helpers: where the store lives, one context manager per run, flat metric logging.

Default store (design §7): sqlite `mlflow.db` at the repo root, artifacts under `mlartifacts/<experiment>`
beside it; `$MLFLOW_TRACKING_URI` overrides the store. mlflow is imported inside the functions, so that
`import ise.tracking` stays cheap.

    with start_run("calibrate", run_name="push_bar", params={"calibrate": cfg.model_dump()}):
        log_metrics_flat({"push_bar": {"correct_guess_success": 0.95}})   # → "push_bar/correct_guess_success"
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import signal
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from ise.constants import DVC_FILE, MLFLOW_ARTIFACTS_DIR, MLFLOW_DB, MLFLOW_URI_ENV, PARAMS_FILE

__all__ = [
    "EXPERIMENT_KIND",
    "EXPERIMENT_KIND_TAG",
    "Interrupted",
    "UI_URL",
    "end_killed",
    "runs_url",
    "stop_on_sigterm",
    "artifact_location",
    "ensure_experiment",
    "flatten",
    "log_metrics_flat",
    "repo_root",
    "start_run",
    "tracking_uri",
]

log = logging.getLogger(__name__)

EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"
"""Tag of every experiment the pipeline creates. MLflow 3's UI opens an experiment without it on its
GenAI overview ("send your first trace"); with it, on the runs list, which is what these experiments hold."""


UI_URL = "http://127.0.0.1:5000"
"""Where `make ui` (`mlflow ui`) serves the store."""


def runs_url(experiment_id: str, ui: str = UI_URL) -> str:
    """The URL of an experiment's runs list. MLflow 3's UI opens an experiment on its GenAI overview in a
    fresh browser unless the URL names the classic view (``workflowType=machine_learning``)."""
    return f"{ui}/#/experiments/{experiment_id}?workflowType=machine_learning"


class Interrupted(KeyboardInterrupt):
    """SIGTERM raised as an exception in the main thread (as Ctrl-C raises KeyboardInterrupt), so that a
    stage's cleanup runs: its MLflow runs end KILLED instead of staying RUNNING."""


def stop_on_sigterm() -> None:
    """Make SIGTERM (what `kill`, DVC on Ctrl-C and job schedulers send) raise :class:`Interrupted`.
    Every stage calls it first; Lightning composes its own SIGTERM handler with this one."""

    def _raise(signum, frame):
        raise Interrupted(f"stopped by signal {signum}")

    signal.signal(signal.SIGTERM, _raise)


def end_killed(run_ids, uri: str | None = None) -> None:
    """Mark these MLflow runs KILLED (a stage stopped by a signal or Ctrl-C); errors while doing so are logged,
    not raised, so that the interrupt itself propagates."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=tracking_uri() if uri is None else uri)
    for run_id in run_ids:
        try:
            client.set_terminated(run_id, "KILLED")
        except Exception as err:  # noqa: BLE001 - the interrupt matters more than the bookkeeping
            log.warning("could not mark MLflow run %s KILLED: %s", run_id, err)


def repo_root(start: str | Path | None = None) -> Path:
    """The nearest directory at or above `start` (default: cwd) holding `params.yaml` or `dvc.yaml`.

    Falls back to `start` itself when no ancestor has either file.
    """
    here = Path.cwd() if start is None else Path(start)
    here = here.resolve()
    for d in (here, *here.parents):
        if (d / PARAMS_FILE).is_file() or (d / DVC_FILE).is_file():
            return d
    return here


def tracking_uri() -> str:
    """`$MLFLOW_TRACKING_URI` if set, else `sqlite:///<repo_root>/mlflow.db` (an absolute path)."""
    env = os.environ.get(MLFLOW_URI_ENV)
    if env:
        return env
    return f"sqlite:///{(repo_root() / MLFLOW_DB).as_posix()}"


def artifact_location(experiment: str, uri: str | None = None) -> str | None:
    """Artifact location for a new experiment: `<dir of the sqlite db>/mlartifacts/<experiment>`.

    With the default store that is `<repo_root>/mlartifacts/<experiment>`; a store that is not a local
    sqlite file (an MLflow server) keeps its own default (None).
    """
    uri = tracking_uri() if uri is None else uri
    parsed = urlparse(uri)
    if parsed.scheme != "sqlite":
        return None
    db_path = unquote(parsed.path)
    if db_path.startswith("//"):  # sqlite:////abs/path → path "//abs/path"
        db_path = db_path[1:]
    elif db_path.startswith("/"):  # sqlite:///rel/path → path "/rel/path", relative to cwd
        db_path = db_path[1:]
    if not db_path or db_path == ":memory:":
        return None
    db = Path(db_path).resolve()
    return (db.parent / MLFLOW_ARTIFACTS_DIR / experiment).as_uri()


def _quiet_mlflow_logs() -> None:
    # The sqlite store runs alembic migrations on first use and logs every step at INFO.
    for name in ("alembic", "alembic.runtime.migration", "mlflow.store.db.utils"):
        logging.getLogger(name).setLevel(logging.WARNING)


def flatten(data: Mapping[str, Any], sep: str = "/", prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings (and dataclasses, params sections) into one level: `{"a": {"b": 1}}` →
    `{"a/b": 1}`."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{sep}{key}" if prefix else str(key)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            value = dataclasses.asdict(value)
        elif hasattr(value, "model_dump") and not isinstance(value, type):  # a pydantic model (ise.params)
            value = value.model_dump()
        if isinstance(value, Mapping):
            out.update(flatten(value, sep=sep, prefix=name))
        else:
            out[name] = value
    return out


def ensure_experiment(experiment: str, uri: str | None = None) -> str:
    """The id of ``experiment`` in the store at ``uri`` (default :func:`tracking_uri`), created if absent.

    A new experiment gets ``artifact_location(experiment, uri)`` and the ``EXPERIMENT_KIND_TAG`` tag;
    an existing one without the tag (made before it was added) gets it. Every stage that logs to
    MLflow goes through here (``start_run``, the evaluation's client, the training's Lightning logger).
    """
    from mlflow.exceptions import MlflowException
    from mlflow.tracking import MlflowClient

    _quiet_mlflow_logs()
    uri = tracking_uri() if uri is None else uri
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        try:
            return client.create_experiment(experiment, artifact_location=artifact_location(experiment, uri),
                                            tags={EXPERIMENT_KIND_TAG: EXPERIMENT_KIND})
        except MlflowException:  # another process created it meanwhile
            exp = client.get_experiment_by_name(experiment)
            if exp is None:
                raise
    if exp.tags.get(EXPERIMENT_KIND_TAG) != EXPERIMENT_KIND:
        client.set_experiment_tag(exp.experiment_id, EXPERIMENT_KIND_TAG, EXPERIMENT_KIND)
    return exp.experiment_id


@contextmanager
def start_run(
    experiment: str,
    run_name: str | None = None,
    params: Mapping[str, Any] | None = None,
    tags: Mapping[str, str] | None = None,
) -> Iterator[Any]:
    """Open an MLflow run in `experiment` (created on first use), log `params`, yield the active run.

    Args:
        experiment: experiment name; created by :func:`ensure_experiment` if it does not exist.
        run_name: display name of the run.
        params: run parameters; nested mappings, dataclasses and params sections are flattened with `.` so that keys read
            like params.yaml paths (`{"calibrate": cfg}` → `calibrate.n_seeds`).
        tags: run tags.

    Yields:
        The `mlflow.ActiveRun`; the run ends when the block exits: FINISHED, FAILED if the block raised,
        KILLED if it was interrupted (Ctrl-C, or SIGTERM after :func:`stop_on_sigterm`).
    """
    import mlflow

    uri = tracking_uri()
    mlflow.set_tracking_uri(uri)
    exp_id = ensure_experiment(experiment, uri)
    mlflow.set_experiment(experiment_id=exp_id)
    run_id = None
    try:
        with mlflow.start_run(run_name=run_name, tags=dict(tags) if tags else None) as run:
            run_id = run.info.run_id
            if params:
                mlflow.log_params(flatten(params, sep="."))
            log.info("MLflow run %s (%s) in experiment %r at %s; runs: %s", run_id, run_name, experiment, uri,
                     runs_url(exp_id))
            yield run
    except KeyboardInterrupt:
        if run_id is not None:
            end_killed([run_id], uri)
        raise


def log_metrics_flat(metrics: Mapping[str, Any], step: int | None = None, prefix: str = "") -> dict[str, float]:
    """Log nested numeric metrics to the active run under flattened `a/b` keys.

    Args:
        metrics: numbers (bools count as 0/1), possibly nested in mappings; None values are skipped.
        step: optional step index for every metric.
        prefix: prepended to every key (`prefix/a/b`).

    Returns:
        The flat dict that was logged.

    Raises:
        TypeError: a value is neither a number, a bool, None nor a mapping (the error names its key).
    """
    import mlflow

    flat: dict[str, float] = {}
    for key, value in flatten(metrics, sep="/", prefix=prefix).items():
        if value is None:
            continue
        if isinstance(value, bool) or isinstance(value, (int, float)) or _is_numpy_number(value):
            flat[key] = float(value)
        else:
            raise TypeError(f"metric {key!r}: expected a number, got {type(value).__name__} {value!r}")
    non_finite = [k for k, v in flat.items() if not math.isfinite(v)]
    if non_finite:
        log.warning("logging non-finite metrics: %s", ", ".join(non_finite))
    if flat:
        mlflow.log_metrics(flat, step=step)
    return flat


def _is_numpy_number(value: Any) -> bool:
    # Avoid importing numpy: numpy scalars expose .item() and a numeric dtype kind.
    kind = getattr(getattr(value, "dtype", None), "kind", None)
    return kind in ("b", "i", "u", "f") and getattr(value, "shape", None) == ()


def main() -> None:
    """`python -m ise.tracking`: each experiment of the store with its run count and its runs-list URL."""
    from mlflow.tracking import MlflowClient

    _quiet_mlflow_logs()
    uri = tracking_uri()
    client = MlflowClient(tracking_uri=uri)
    print(f"MLflow store {uri}; serve it with `make ui`, then open:")
    for exp in client.search_experiments():
        n = len(client.search_runs([exp.experiment_id], max_results=1000))
        print(f"  {exp.name:<16} {n:>5} runs  {runs_url(exp.experiment_id)}")


if __name__ == "__main__":
    main()
