import pytest
from casadi_scratch import acados_overwritten_site


@pytest.fixture(scope="session")
def acados_overwritten(tmp_path_factory):
    """casadi 3.8's folder with comma-deps-acados' copies written over it (skips if those
    copies are not on disk)."""
    return acados_overwritten_site(tmp_path_factory)
