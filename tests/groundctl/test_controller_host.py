"""groundctl.controller_host declares exactly what FleetController's mixins share (the part mypy cannot check).

mypy reports a mixin that reads or calls a name ControllerHost does not declare, and a FleetController that
lacks one of its methods; but an assignment ``self.pasued = True`` in a mixin method silently defines a new
attribute of that mixin. These tests close that gap from the source.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

from groundctl import controller, controller_host, guard, launch, low_fuel, operator_commands, replanning

MIXINS = (guard.GuardMixin, launch.LaunchMixin, low_fuel.LowFuelMixin, operator_commands.OperatorMixin,
          replanning.ReplanningMixin)


def _class_node(cls: type) -> ast.ClassDef:
    tree = ast.parse(Path(inspect.getfile(cls)).read_text())
    return next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls.__name__)


def _self_stores(node: ast.AST) -> set[str]:
    """Names assigned as ``self.<name> = ...`` (plain, augmented, annotated, tuple targets) under ``node``."""
    stored: set[str] = set()
    for sub in ast.walk(node):
        if isinstance(sub, ast.Attribute) and isinstance(sub.ctx, ast.Store) \
                and isinstance(sub.value, ast.Name) and sub.value.id == "self":
            stored.add(sub.attr)
    return stored


def _declared() -> set[str]:
    return set(controller_host.ControllerHost.__annotations__)


def test_every_attribute_a_mixin_assigns_is_declared_by_the_host() -> None:
    declared = _declared()
    for mixin in MIXINS:
        undeclared = _self_stores(_class_node(mixin)) - declared
        assert not undeclared, f"{mixin.__name__} assigns {sorted(undeclared)}, not declared in ControllerHost"


def test_the_controller_initialises_every_declared_attribute() -> None:
    init = next(n for n in _class_node(controller.FleetController).body
                if isinstance(n, ast.FunctionDef) and n.name == "__init__")
    missing = _declared() - _self_stores(init)
    assert not missing, f"FleetController.__init__ does not set {sorted(missing)}"


def test_every_declared_method_is_implemented_and_the_mixins_stay_plain_at_run_time() -> None:
    methods = [n.name for n in _class_node(controller_host.ControllerHost).body
               if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    assert methods
    for name in methods:
        impl = getattr(controller.FleetController, name)
        assert not getattr(impl, "__isabstractmethod__", False), name
        assert impl.__qualname__.split(".")[0] != "ControllerHost", name
    # The host is a type-checking base only: the controller's MRO is its mixins and object.
    assert controller_host.ControllerHost not in controller.FleetController.__mro__
    for mixin in MIXINS:
        assert mixin.__bases__ == (object,)
