"""A copy of a trained model whose classifier file a test rewrites: what an older mapcli
wrote, or a damaged one, through the model store's own writer (hashes kept right)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any


class StoredClassifier:
    """``model`` copied to ``dest``; :attr:`payload` is its classifier.joblib as read."""

    def __init__(self, model: Path, dest: Path) -> None:
        from mapcli.model_store import CLASSIFIER_FILE, load_joblib, read_model

        shutil.copytree(model, dest)
        self.path = dest
        self._snapshot = read_model(dest)
        self.payload: dict[str, Any] = load_joblib(self._snapshot.files[CLASSIFIER_FILE])

    def store(self, payload: dict[str, Any]) -> None:
        """Write ``payload`` as the copy's classifier.joblib (the manifest kept)."""
        from mapcli.model_store import CLASSIFIER_FILE, dump_joblib, write_model

        write_model(self.path, self._snapshot.manifest,
                    {**self._snapshot.files, CLASSIFIER_FILE: dump_joblib(payload)})

    def without(self, key: str) -> None:
        """Store the payload without ``key``: a classifier from before it was kept."""
        self.store({k: v for k, v in self.payload.items() if k != key})
