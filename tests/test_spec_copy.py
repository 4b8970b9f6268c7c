"""docs/spec.md is the SPEC of ../shared/SPEC.md, word for word, so the two cannot drift.

The SPEC the code follows lives outside the repository (``../shared/SPEC.md``) where this
project is developed; a clone or a package has only its copy in the docs. Where both
exist, they must be equal: change the SPEC there and copy it here (``cp
../shared/SPEC.md docs/spec.md``) in the same change.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COPY = ROOT / "docs" / "spec.md"
SHARED = ROOT.parent / "shared" / "SPEC.md"


def test_the_docs_hold_the_spec():
    text = COPY.read_text(encoding="utf-8")
    assert text.startswith("# decpomdp"), "docs/spec.md should open with the SPEC's title"
    assert "## 10. Planners: one vocabulary" in text


@pytest.mark.skipif(not SHARED.is_file(), reason="no ../shared/SPEC.md beside this clone")
def test_the_copy_equals_the_shared_spec():
    assert COPY.read_text(encoding="utf-8") == SHARED.read_text(encoding="utf-8"), (
        "docs/spec.md differs from ../shared/SPEC.md: copy it again "
        "(cp ../shared/SPEC.md docs/spec.md)"
    )
