"""The type stubs (im2path/_native.pyi) name exactly what the compiled module has, with the
same parameters, kinds and defaults."""

import ast
import inspect
from pathlib import Path

import pytest

from im2path import _native

STUBS = ast.parse((Path(__file__).resolve().parents[1] / "im2path" / "_native.pyi").read_text())


NONE = inspect.Parameter.empty  # "no default", as opposed to a default of None


def stub_parameters(fn):
    """(name, kind, default value) of a stub `def`, without self."""
    args = fn.args
    out = []
    positional = args.posonlyargs + args.args
    defaults = [NONE] * (len(positional) - len(args.defaults)) + [ast.literal_eval(d) for d in args.defaults]
    for a, d in zip(positional, defaults):
        out.append((a.arg, "positional", d))
    for a, d in zip(args.kwonlyargs, args.kw_defaults):
        out.append((a.arg, "keyword", NONE if d is None else ast.literal_eval(d)))
    return [p for p in out if p[0] != "self"]


def runtime_parameters(obj):
    sig = inspect.signature(obj)
    kinds = {inspect.Parameter.KEYWORD_ONLY: "keyword"}
    return [
        (p.name, kinds.get(p.kind, "positional"), p.default)
        for p in sig.parameters.values()
        if p.name != "self"
    ]


def defaults_agree(stub, runtime):
    # pyo3 writes a default it cannot render (a Rust `vec![...]`) as `...`.
    if runtime is Ellipsis:
        return stub is not NONE
    if isinstance(stub, tuple) and isinstance(runtime, (list, tuple)):
        return list(stub) == list(runtime)
    return stub == runtime


def callables():
    for node in STUBS.body:
        if isinstance(node, ast.FunctionDef):
            yield node.name, getattr(_native, node.name), node
        elif isinstance(node, ast.ClassDef):
            cls = getattr(_native, node.name)
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    target = cls if item.name == "__init__" else getattr(cls, item.name)
                    yield f"{node.name}.{item.name}", target, item


@pytest.mark.parametrize("name, obj, fn", list(callables()), ids=lambda v: v if isinstance(v, str) else "")
def test_every_stub_signature_matches_the_module(name, obj, fn):
    stub, runtime = stub_parameters(fn), runtime_parameters(obj)
    assert [(n, k) for n, k, _ in stub] == [(n, k) for n, k, _ in runtime], name
    for (n, _, sd), (_, _, rd) in zip(stub, runtime):
        assert defaults_agree(sd, rd), f"{name}({n}): stub default {sd}, module {rd!r}"


def test_stubs_and_module_name_the_same_things():
    stubbed = {n.name for n in STUBS.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    stubbed |= {n.target.id for n in STUBS.body if isinstance(n, ast.AnnAssign)}
    public = {n for n in dir(_native) if not n.startswith("_")} | {"__version__"}
    assert stubbed - {"ArrayLike", "F64", "Rollout"} == public
    for node in STUBS.body:
        if isinstance(node, ast.ClassDef):
            cls = getattr(_native, node.name)
            attrs = {i.target.id for i in node.body if isinstance(i, ast.AnnAssign)}
            defs = {i.name for i in node.body if isinstance(i, ast.FunctionDef) and not i.name.startswith("_")}
            inherited = set(dir(Exception)) if issubclass(cls, Exception) else set()
            runtime = {n for n in dir(cls) if not n.startswith("_")} - inherited
            assert attrs | defs == runtime, node.name
