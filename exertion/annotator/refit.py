"""Refitting the proposals to the annotator's keys so far (Ctrl+R).

The face track is the session's (``exertion assist`` measured it once);
the fit is ``assist --calibrate``'s, on a copy of this annotator's keys as
they are now, in a child process (in a thread of this one, its numpy and
scikit-learn work held the interpreter lock the UI thread needs: the
window's 10 ms timer stalled up to 62 ms). The layer it makes
(``assist-<name>``) replaces the one shown and is written to the session
folder.
"""

from __future__ import annotations

from exertion.annotator.workers import TaskWorker
from exertion.assist.pipeline import refit, settings_of


class ProposalRefit:
    """The window's refit: one at a time, said in the status bar."""

    def __init__(self, window):
        self.w = window
        self.worker = TaskWorker("refit")
        self._pool = None            # the child process, started on the first refit
        self.worker.done.connect(self._done)
        self.worker.failed.connect(lambda m: self.w.show_banner(f"refit: {m}"))

    def start(self) -> str:
        w = self.w
        snapshot = w.store.annotation.copy()
        settings = settings_of(w.proposals)
        if not self.worker.run(lambda: self._child().submit(refit, w.session, snapshot,
                                                            settings).result()):
            return "a refit is running already"
        n = snapshot.key_count
        return f"refitting the proposals to your {n} keys…"

    def _done(self, result):
        layer, path = result
        self.w.set_proposals(layer, path)
        cal = layer.provenance.get("calibration", {})
        errs = [f["rmse_cv"] for f in cal.get("channels", {}).values()
                if f.get("rmse_cv") is not None]
        self.w.say(f"proposals refitted to {cal.get('annotator', 'your')}'s keys"
                   + (f": held-out error {min(errs):.2f}-{max(errs):.2f}" if errs else ""), 8000)
        for note in cal.get("notes", [])[:2]:
            self.w.show_banner(f"refit: {note}")

    def _child(self):
        """One process for refits, kept for the next (runs on the worker thread)."""
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def stop(self):
        self.worker.stop()
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
