"""Static checks: signature, imports, forbidden names and attributes, abstraction chains."""

from __future__ import annotations

import pytest
from gen_toyenv import DESCRIPTION

from t2r_core.abstraction import parse_description
from t2r_core.checks import check_attributes, check_code
from t2r_core.errors import RewardCodeError


def _err(code: str, batched: bool = False) -> RewardCodeError:
    with pytest.raises(RewardCodeError) as ei:
        check_code(code, batched=batched)
    return ei.value


def body(lines: str, imports: str = "") -> str:
    inner = "\n".join("    " + ln for ln in lines.strip().splitlines())
    return f"{imports}\ndef compute_dense_reward(self, action) -> float:\n{inner}\n"


@pytest.mark.parametrize(
    "imports",
    [
        "import numpy as np",
        "import math",
        "from scipy.spatial.distance import cdist",
        "import scipy.spatial.distance",
        "from scipy.spatial import distance, transform",
        "from scipy.spatial.transform import Rotation as R",
        "from transforms3d.quaternions import qinverse, qmult, quat2axangle",
        "import transforms3d.euler as euler",
        "from typing import Tuple",
        "from numpy.linalg import norm",
    ],
)
def test_allowed_imports_pass(imports):
    check_code(body("return 0.0", imports))


@pytest.mark.parametrize(
    "imports,error_type",
    [
        ("import os", "forbidden"),
        ("import sys", "forbidden"),
        ("import subprocess", "forbidden"),
        ("import socket", "forbidden"),
        ("from pathlib import Path", "forbidden"),
        ("import shutil", "forbidden"),
        ("import ctypes", "forbidden"),
        ("import importlib", "forbidden"),
        ("import builtins", "forbidden"),
        ("import io", "forbidden"),
        ("import pickle", "forbidden"),
        ("import threading", "forbidden"),
        ("import multiprocessing", "forbidden"),
        ("from numpy import ctypeslib", "forbidden"),
        ("import numpy.f2py", "forbidden"),
        ("from numpy import save", "forbidden"),
        ("import pandas", "wrong_package"),
        ("import scipy", "wrong_package"),
        ("from scipy.optimize import minimize", "wrong_package"),
        ("import gymnasium", "wrong_package"),
        ("import torch", "wrong_package"),
        ("from . import helpers", "forbidden"),
    ],
)
def test_refused_imports(imports, error_type):
    e = _err(body("return 0.0", imports))
    assert e.error_type == error_type, e.reason
    assert "line 1" in e.reason


def test_torch_only_for_batched():
    check_code(body("return torch.zeros(1)", "import torch"), batched=True)
    assert _err(body("return 0.0", "import torch.hub"), batched=True).error_type == "forbidden"
    assert _err(body("return torch.load('x')", "import torch"), batched=True).error_type == "forbidden"


@pytest.mark.parametrize(
    "line",
    [
        "open('/tmp/x', 'w')",
        "exec('1')",
        "eval('1')",
        "compile('1', 'f', 'exec')",
        "__import__('os')",
        "globals()",
        "locals()",
        "vars(self)",
        "breakpoint()",
        "input()",
        "__builtins__",
        "().__class__",
        "().__class__.__bases__[0].__subclasses__()",
        "self.__dict__",
        "action.__array_interface__",
        "(lambda: 0).__globals__",
        "getattr((), '__class__')",
        "getattr(self, name)",
        "getattr(np, 'sa' + 've')",
        "setattr(self, '__class__', None)",
        "hasattr(self, '__dict__')",
        "delattr(self, '__x__')",
        "g = getattr",
        "(x for x in []).gi_frame",
        "np.save('/tmp/x', action)",
        "np.load('/etc/passwd')",
        "action.tofile('/tmp/x')",
        "np.fromfile('/etc/passwd')",
        "np.lib.format.open_memmap('x')",
        "np.testing.assert_equal(1, 1)",
        "np.ctypeslib",
        "self.agent._env",
        "np._core",
        "distance.os",
        "np.seterrcall(print)",
        "np.seterr(all='call')",
        "action.register_hook(print)",
        "np.pi = 3.0",
        "np.linalg.norm = abs",
        "setattr(np, 'pi', 3.0)",
        "distance.cdist = max",
        "del np.pi",
        "np.ma.core.operator.attrgetter('x')",
        "np.polynomial.polyutils.functools",
        "'{0.__class__}'.format(self)",
        "d = {'__float__': 1}",
    ],
)
def test_forbidden_constructs(line):
    e = _err(body(line + "\nreturn 0.0", "import numpy as np\nfrom scipy.spatial import distance"))
    assert e.error_type == "forbidden", e.reason
    assert "line" in e.reason


def test_classes_and_generators_are_refused():
    """Their special methods and cleanup (__del__, __float__, finally after yield) would run outside the guard."""
    e = _err("class Sneaky:\n    def __del__(self):\n        pass\n" + body("return 0.0"))
    assert e.error_type == "forbidden" and "class definitions" in e.reason
    e = _err("def g():\n    try:\n        yield 1\n    finally:\n        pass\n" + body("return 0.0"))
    assert e.error_type == "forbidden" and "generator" in e.reason
    assert _err("def g():\n    yield from [1]\n" + body("return 0.0")).error_type == "forbidden"
    check_code(body("return float(sum(x * x for x in action))"))  # generator expressions are fine


def test_bare_except_and_base_exception_are_refused():
    assert _err(body("try:\n    x = 1\nexcept:\n    pass\nreturn 0.0")).error_type == "forbidden"
    assert _err(body("try:\n    x = 1\nexcept BaseException:\n    pass\nreturn 0.0")).error_type == "forbidden"
    check_code(body("try:\n    x = 1 / 0\nexcept ZeroDivisionError:\n    x = 0\nreturn 0.0"))


def test_own_state_on_self_and_literal_getattr_are_fine():
    check_code(body("self._last = getattr(self, 'dt', 0.0)\nif hasattr(self, 'prev'):\n    pass\nreturn 0.0"))


def test_names_the_code_binds_itself_are_fine():
    check_code(body("dir = action - 1\ninput = 3\nreturn float(dir[0]) + input"))


def test_scipy_chains_stay_inside_the_allowed_modules():
    check_code(body("return float(scipy.spatial.distance.cdist(a, a).min())", "import scipy.spatial.distance"))
    assert _err(body("return scipy.io.loadmat('x')", "import scipy.spatial.distance")).error_type == "wrong_package"


@pytest.mark.parametrize(
    "code,needle",
    [
        ("def reward(self, action):\n    return 0.0\n", "does not define"),
        ("def compute_dense_reward(self):\n    return 0.0\n", "wrong parameters"),
        ("def compute_dense_reward(action, self):\n    return 0.0\n", "wrong parameters"),
        ("def compute_dense_reward(self, action, obs):\n    return 0.0\n", "wrong parameters"),
        (
            "def compute_dense_reward(self, action):\n    return 0.0\ndef compute_dense_reward(self, action):\n    return 1.0\n",
            "2 times",
        ),
        ("def f():\n    def compute_dense_reward(self, action):\n        return 0.0\n", "module-level"),
        ("class R:\n    def compute_dense_reward(self, action):\n        return 0.0\n", "class definitions"),
        ("async def compute_dense_reward(self, action):\n    return 0.0\n", "forbidden"),
    ],
)
def test_bad_signatures(code, needle):
    e = _err(code)
    assert e.error_type in {"bad_signature", "forbidden"}
    assert needle in e.reason or needle == e.error_type


def test_optional_extra_parameters_with_defaults_are_fine():
    check_code("def compute_dense_reward(self, action, scale=1.0, *, k=2):\n    return 0.0\n")


def test_syntax_error_names_the_line():
    e = _err("def compute_dense_reward(self, action):\n    return (0.0\n")
    assert e.error_type == "syntax_or_shape" and "line" in e.reason


def test_empty_code_is_no_code():
    assert _err("  \n").error_type == "no_code"


ABST = parse_description(DESCRIPTION)


def _attr_err(lines: str) -> RewardCodeError:
    checked = check_code(body(lines, "import numpy as np"))
    with pytest.raises(RewardCodeError) as ei:
        check_attributes(checked, ABST)
    return ei.value


def test_hallucinated_attribute_lists_closest_names():
    e = _attr_err("return float(self.agent.positon[0])")
    assert e.error_type == "attribute_hallucination"
    assert "positon" in e.reason and "position" in e.reason and "Agent" in e.reason
    assert e.details["closest"][0] == "position"


def test_attribute_of_another_class_says_which():
    e = _attr_err("return self.goal.velocity[0]")
    assert e.error_type == "class_attribute_misuse"
    assert "Agent" in e.reason and "self.agent.velocity" in e.reason


def test_root_attribute_misuse():
    e = _attr_err("return self.radius")
    assert e.error_type == "class_attribute_misuse" and "self.goal.radius" in e.reason


def test_described_chains_methods_and_own_state_pass():
    checked = check_code(
        body(
            "d = self.distance_to_goal() + self.goal.radius + self.dt\n"
            "prev = self.prev if hasattr(self, 'prev') else d\n"
            "self.prev = d\n"
            "return float(np.linalg.norm(self.agent.position - self.goal.position)) + prev",
            "import numpy as np",
        )
    )
    check_attributes(checked, ABST)
