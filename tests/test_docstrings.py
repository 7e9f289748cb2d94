"""Every public function of cempack has a numpydoc docstring whose parameters are the
function's: names in the order of the signature, none missing, none extra."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest
from numpydoc.docscrape import NumpyDocString

import cempack


def _public_modules():
    for info in pkgutil.walk_packages(cempack.__path__, "cempack."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        yield importlib.import_module(info.name)


def _public_callables():
    seen = set()
    for mod in _public_modules():
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if inspect.isfunction(obj) and obj.__module__.startswith("cempack"):
                key = f"{obj.__module__}.{obj.__qualname__}"
                if key not in seen:
                    seen.add(key)
                    yield key, obj
            elif inspect.isclass(obj) and obj.__module__.startswith("cempack"):
                for mname, meth in vars(obj).items():
                    if mname.startswith("_") or not inspect.isfunction(meth):
                        continue
                    key = f"{obj.__module__}.{obj.__qualname__}.{mname}"
                    if key not in seen:
                        seen.add(key)
                        yield key, meth


def _signature_names(fn) -> list[str]:
    names = []
    for p in inspect.signature(fn).parameters.values():
        if p.name in ("self", "cls"):
            continue
        names.append(("**" if p.kind is p.VAR_KEYWORD else "") + p.name)
    return names


def _documented_names(doc: NumpyDocString) -> list[str]:
    out = []
    for p in doc["Parameters"]:
        out += [n.strip().lstrip("*") for n in p.name.split(",")]
    return out


CALLABLES = dict(_public_callables())


def test_the_public_api_is_found():
    assert "cempack.simulation.packing.registry.pack_spheres" in CALLABLES
    assert "cempack.simulation.spacing.statistics.knn_spacing" in CALLABLES
    assert len(CALLABLES) > 100


@pytest.mark.parametrize("name", sorted(CALLABLES))
def test_documented_parameters_match_the_signature(name):
    fn = CALLABLES[name]
    assert fn.__doc__, f"{name} has no docstring"
    sig = _signature_names(fn)
    want = [n.lstrip("*") for n in sig]
    doc = NumpyDocString(inspect.getdoc(fn))
    got = _documented_names(doc)
    if sig and sig[-1].startswith("**") and got != want:
        # keyword options passed on may be documented one by one instead of as **name
        named = want[:-1]
        assert got[: len(named)] == named and len(got) > len(named), f"{name}: {got}"
    elif want:
        assert got == want, f"{name}: documented {got}, signature {want}"
    else:
        assert got == [], f"{name} documents parameters it does not have: {got}"


def test_the_checker_sees_a_wrong_docstring():
    def f(a, b):
        """Sum.

        Parameters
        ----------
        a : float
            First.
        c : float
            Not there.
        """

    assert _documented_names(NumpyDocString(inspect.getdoc(f))) != _signature_names(f)
