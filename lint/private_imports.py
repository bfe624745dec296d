"""An import-linter contract: no module imports a private (``_name``) from another module.

A leading underscore says "internal to this module"; importing one elsewhere hides a coupling
the layers contract cannot see. Reads the sources with :mod:`ast` (no code is imported).
"""

from __future__ import annotations

import ast
from pathlib import Path

from importlinter import Contract, ContractCheck, fields, output


class NoPrivateImportsContract(Contract):
    root = fields.StringField()

    def check(self, graph, verbose: bool) -> ContractCheck:  # noqa: ARG002 - the API's signature
        violations = []
        for module in sorted(graph.modules):
            if not module.startswith(str(self.root)):
                continue
            path = _source(module)
            if path is None:
                continue
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if not isinstance(node, ast.ImportFrom) or node.module is None or node.level:
                    continue
                if node.module == module:
                    continue
                for alias in node.names:
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        violations.append(
                            f"{module}:{node.lineno} imports {node.module}.{alias.name}"
                        )
        return ContractCheck(kept=not violations, metadata={"violations": violations})

    def render_broken_contract(self, check: ContractCheck) -> None:
        for line in check.metadata["violations"]:
            output.print_error(line)


def _source(module: str) -> Path | None:
    base = Path(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None
