"""Run every derivation, check it, and produce the generated files' contents."""

from __future__ import annotations

from pathlib import Path

from derivations import dynamics, emit, estimation_model, polar, tensor

#: Generated module name -> (title, derivation module).
MODULES = {
    "tensor": ("1D trifocal tensor from poses and its rates.", tensor),
    "dynamics": ("Image-based scheme: outputs and decoupling matrices.", dynamics),
    "estimation_model": (
        "Robot model, EKF measurement, observability and IO linearisation.",
        estimation_model,
    ),
    "polar": ("Image-based polar law: terms from the tensor, law, Lyapunov.", polar),
}


def generate(root: Path) -> dict[Path, str]:
    """Verify all derivations and return ``{path: text}`` of every generated file.

    Raises ``AssertionError`` naming the claim if a symbolic check fails.
    """
    files: dict[Path, str] = {}
    sections = []
    gen = root / "tt1d_ctrl" / "_generated"
    for name, (title, module) in MODULES.items():
        proven = module.verify()
        specs = module.functions()
        files[gen / f"{name}.py"] = emit.module_source(title, name, specs)
        sections.append((title, specs, proven))
    files[gen / "__init__.py"] = emit.registry_source(list(MODULES))
    files[root / "reports" / "derivations.md"] = emit.latex_source(sections)
    return files
