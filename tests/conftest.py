import numpy as np
import pytest


@pytest.fixture
def rng():
    """A seeded generator; also seeds numpy's global state, which control.rss uses."""
    np.random.seed(20261214)
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def launch_vehicle_study_run(tmp_path_factory):
    """The shipped launch-vehicle study, run once per session through ``workbench run``:
    ``(exit code, StudyOutcome, report folder)``.  The end-to-end study test and the
    document-figure test (tests/test_docs_figures.py) share this one run."""
    from tests.studies.test_study import LV, _run_study_cli

    out = tmp_path_factory.mktemp("launch_vehicle_study") / "lv"
    rc, outcome = _run_study_cli(LV, out)
    return rc, outcome, out


@pytest.fixture
def qz_fails(monkeypatch):
    """LAPACK's ``dggev`` reports a failed QZ iteration (info 7), as extreme parameters can make
    it; every other output is the real one."""
    import scipy.linalg.lapack

    real = scipy.linalg.lapack.dggev

    def failing(*args, **kwargs):
        out = list(real(*args, **kwargs))
        out[-1] = 7
        return tuple(out)
    monkeypatch.setattr(scipy.linalg.lapack, "dggev", failing)
