"""The examples in the docstrings of the newer modules run as written."""
import doctest
import importlib

import pytest

MODULES = ["visuotactile.simulation", "visuotactile.depth_image", "visuotactile.io",
           "visuotactile.completion", "visuotactile.completion.base",
           "visuotactile.sensing.guarded_touch", "visuotactile.sensing.active", "visuotactile.rosbag",
           "visuotactile.models.device", "visuotactile.completion.noise",
           "visuotactile.grasping.statistics", "visuotactile.grasping.plan",
           "visuotactile.grasping.ranking", "visuotactile.grasping.table", "visuotactile.metrics",
           "visuotactile.plane", "visuotactile.hand.clearance", "visuotactile.grasping.touch_focus",
           "visuotactile.hand.motion"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
