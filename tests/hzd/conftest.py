import pytest

from twistwalk.hzd.design import design_gait
from twistwalk.hzd.gait import HzdProblem
from twistwalk.hzd.model import RabbitModel

#: Small collocation so that the session solves once in ~15 s.
TEST_PROBLEM = HzdProblem(intervals=20)


@pytest.fixture(scope="session")
def rabbit():
    return RabbitModel()


@pytest.fixture(scope="session")
def gait(rabbit):
    return design_gait(TEST_PROBLEM, rabbit, samples=200)
