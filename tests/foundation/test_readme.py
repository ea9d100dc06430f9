"""The README's config reference names every key of the schema."""

from __future__ import annotations

import re

from pydantic import BaseModel

from rnpid_verify.config import Config
from tests.conftest import ROOT


def _keys(model, prefix=""):
    for name, field in model.model_fields.items():
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            yield from _keys(ann, f"{prefix}{name}.")
        else:
            yield prefix + name


def test_every_key_is_documented():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"`([A-Za-z_][\w.]*)`", text))
    # Rows such as `simulation.lugre.sigma0`, `.sigma1` document siblings by their last part.
    siblings = set(re.findall(r"`\.(\w+)`", text))
    missing = [k for k in _keys(Config)
               if k not in documented and k.split(".")[-1] not in siblings]
    assert not missing, f"README lacks: {missing}"


def test_quick_start_has_two_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", quick, re.S)
    assert len(blocks) == 2 and all(b.strip().count("\n") == 0 for b in blocks)
    assert "examples/paper_case1.toml" in blocks[0] and "pytest" in blocks[1]
