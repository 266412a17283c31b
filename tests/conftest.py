import numpy as np
import pytest


@pytest.fixture
def rng():
    """A seeded generator; also seeds numpy's global state, which control.rss uses."""
    np.random.seed(20261214)
    return np.random.default_rng(20261214)
