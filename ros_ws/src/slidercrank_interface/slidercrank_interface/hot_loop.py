"""What a Python 1 kHz hot loop needs besides ros2_control's three (:mod:`.realtime`).

ros2_control's ``thread_priority``, ``lock_memory`` and ``cpu_affinity`` are in
:mod:`slidercrank_interface.realtime`. One more belongs to a Python hot loop: the cyclic garbage
collector, which otherwise runs a collection at whichever allocation crosses its threshold, in
whichever thread, holding the interpreter from the loop; :class:`IdleCollector` runs it in the
loop's slack instead. Measured figures are in docs/realtime.md.
"""

from __future__ import annotations

import gc


class IdleCollector:
    """The cyclic garbage collector run by the loop, in its slack, instead of by allocations.

    :meth:`start` (once the process is set up) moves every object that exists into the
    permanent generation (``gc.freeze``: the modules, the node, the messages' classes, never
    scanned again) and turns automatic collection off. The loop then calls :meth:`collect_due`
    where it would otherwise wait (just after a publish, the next deadline ~1 ms away): it runs
    the collection that Python's own thresholds say is due, young generations only most of the
    time, and nothing when none is due. Reference counting frees everything else at once, as
    always; only cycles wait for the next call. :meth:`stop` gives Python its collector back.

    Only for a loop that is its process's business: the collector is the process's, and a node
    embedded in another process (a test, a composition) must leave it to its host.
    """

    def __init__(self, active: bool = True) -> None:
        """:param active: false: every method does nothing (a node embedded in another process)."""
        self.active = active
        self.thresholds = gc.get_threshold()
        self.collections = [0, 0, 0]  # by generation, run by collect_due
        self._was_enabled = gc.isenabled()

    def start(self) -> None:
        """Freeze what exists and take collection over from the allocator."""
        if not self.active:
            return
        gc.collect()
        gc.freeze()
        gc.disable()

    def collect_due(self) -> int:
        """Run the collection that is due (Python's thresholds), if any.

        :returns: the generation collected, or -1 when none was due.
        """
        count0, count1, count2 = gc.get_count()
        t0, t1, t2 = self.thresholds
        if not self.active or t0 <= 0 or count0 < t0:
            return -1
        generation = 0
        if count1 >= t1:
            generation = 2 if count2 >= t2 else 1
        gc.collect(generation)
        self.collections[generation] += 1
        return generation

    def stop(self) -> None:
        """Automatic collection as before :meth:`start` (frozen objects stay frozen)."""
        if self.active and self._was_enabled:
            gc.enable()
