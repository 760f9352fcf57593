"""The companion's socket loop: two :class:`~hexlink.link.UdpEndpoint` links around a
:class:`~hexlink.companion.core.CompanionCore`.

All the companion's rules are the core's; this loop owns the sockets and the clock and
decides what runs when. The control step comes first whatever arrives on the
ground-station port. One pass, in this order:

1. **Plant.** Whatever waits on the plant link goes to the core at once (its backlog rule
   needs the whole batch) and every state's answer goes out before anything else. The
   loop waits (poll) only when nothing waits there.
2. **Ground stations, within a budget per control period.** Datagrams are read and
   handed to the core one by one until the period's input budget is spent, the socket is
   empty, or a plant datagram is waiting (checked after each one: the plant never waits
   behind more than one ground-station datagram). What is not read waits in the socket
   buffer (1 MB; beyond it the kernel drops, as any UDP link does), and once the input
   budget is spent the loop waits on the plant socket alone. A flooding source's datagrams
   beyond its share are shed before parsing (:meth:`CompanionCore.gcs_admit`: a read and a
   look-up each), so a flood drains from the buffer fast and the other stations' datagrams
   do not wait behind it. A datagram larger than
   :data:`MAX_GCS_DATAGRAM_BYTES` is dropped unparsed (counted): parsing garbage costs per
   byte, and no ground station sends such a datagram.
3. **Paced output.** The core's paced answers (:meth:`CompanionCore.paced`: parameter
   lists, mission downloads, requested messages) as the bandwidth allows, within the
   period's output budget (its own, so that a flood of input cannot starve the answers),
   stopping as soon as a plant datagram waits.
4. **Timers** (:meth:`CompanionCore.tick`).

The budget
----------
Per control period the ground stations get ``gcs_budget_fraction`` (one half) of the
period's *slack*: the measured wall interval between plant states less the measured CPU
time the control step takes (on_plant, its answer and its telemetry, filtered), at least
``gcs_budget_floor_s`` (0.1 ms) and at most ``gcs_budget_ceiling_s`` (2 ms), half of it
for input and half for paced output. The budget starts again with each answered batch of
states (while the plant is silent: every four ceilings, 8 ms). A loop that is behind (the
last batch held more than one new state: at least a period was missed) gives the ground
stations the floor only, until it is on time again: on a shared machine the wall slack is
not CPU the companion will get. At ``--speed 5`` a state
comes every 0.8 ms of wall time and its control step takes about 0.35 ms of an
interpreted build, so the ground stations get about 0.2 ms and the plant process and the
rest of a shared machine keep the last quarter; at ``--speed 1`` (4 ms) they get the
ceiling. The floor is one or two datagrams a period: a flood never stops the ground
stations' service, and never costs the control step more than that. The slack, not
the interval, because the interval alone would hand the ground stations time the control
step needs (a fixed share of 0.8 ms plus 0.35 ms of control leaves too little for the
plant and the OS on two loaded cores; measured: a quarter of the interval for each of
input and output let a flood push the companion into skipping a quarter of the states).

Lateness
--------
For every batch of plant states the loop measures the wall time from the state's arrival
to its answer going out and keeps the worst (:attr:`CompanionLoop.worst_control_lateness_s`)
and a histogram. The arrival is bounded from below, not guessed: a state found waiting
arrived after the last moment the loop knew the plant socket empty (it looks after every
ground-station datagram and every few paced sends), and a state that woke the poll
arrived as the poll returned. The figure is therefore an upper bound that includes every
span in which the loop was busy elsewhere (only the kernel's wake-up latency is outside
it). With each arrival bound the loop notes its thread's CPU time, so a lateness splits
into the time the loop was running (its own work: the control step, ground stations) and
the time it was not (the OS ran something else): :attr:`CompanionLoop.worst_control_busy_s`
is the most CPU time any answer waited for. The largest wall gap between two answers is
kept too (:attr:`CompanionLoop.worst_answer_gap_s`; it includes the plant's own delays).
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable

from hexlink.companion.core import CompanionCore, Link, Send
from hexlink.link import DEFAULT_HOST, QGC_PORT, Address, Packet, Poller, UdpEndpoint, mavlink

__all__ = ["MAX_GCS_DATAGRAM_BYTES", "CompanionLoop", "freeze_startup_objects", "open_gcs_link",
           "open_plant_link"]

_MAX_DATAGRAMS_PER_PASS = 256  # plant datagrams handed to the core in one batch at most
MAX_GCS_DATAGRAM_BYTES = 2048
"""A ground-station datagram longer than this is dropped unparsed (MAVLink frames are at most
280 bytes; a sender that packs several in a datagram stays within one Ethernet MTU)."""
_PACED_CHUNK = 4  # paced datagrams asked for between two looks at the plant socket
_SHED_PER_LOOK = 16  # shed datagrams (microseconds each) between two looks at the plant socket
_INTERVAL_GAIN = 0.05  # first-order filter of the measured wall interval between states
_MAX_INTERVAL_S = 0.1  # longer gaps are silences, not the state rate
_HISTOGRAM_BIN_S = 1e-4
_HISTOGRAM_BINS = 1000  # 0.1 ms bins up to 100 ms; the last bin holds everything above
_cpu = time.thread_time  # this thread's CPU time: how much of a lateness the loop was running


def freeze_startup_objects() -> None:
    """Keep what exists now (modules, pymavlink's tables) out of every full garbage
    collection: a full pass over them takes about 17 ms, four control periods at 4x real
    time, and it comes at random. Objects made later are collected as usual."""
    gc.collect()
    gc.freeze()


def open_gcs_link(port: int, signing_key: bytes | None = None, host: str = DEFAULT_HOST, *,
                  system_id: int = 1, push: bool = True) -> UdpEndpoint:
    """The GCS endpoint on ``host``:``port`` (127.0.0.1 unless asked: a ground station on
    another machine is an explicit choice), speaking as ``system_id`` and pushing (``push``)
    to QGroundControl's 127.0.0.1:14550, as every PX4 SITL instance's GCS link does.

    With ``signing_key`` everything sent is signed and received messages are marked
    signed or not; the vehicle (``require_signing``) decides what to refuse.
    """
    to_qgc = push and port != QGC_PORT
    return UdpEndpoint((host, port), src_system=system_id, push_to=((DEFAULT_HOST, QGC_PORT),) if to_qgc else (),
                       signing_key=signing_key)


def open_plant_link(signing_key: bytes | None = None, system_id: int = 1) -> UdpEndpoint:
    """An ephemeral plant-side endpoint that decodes only what the companion reads.

    With ``signing_key`` (the plant's ``--signing-key``) everything sent to the plant is
    signed and everything received without a valid signature is refused at the link, so a
    stranger on a shared host can neither feed the companion states nor read as the plant.
    """
    if signing_key is None:
        return UdpEndpoint((DEFAULT_HOST, 0), src_system=system_id, decode_ids=(mavlink.MAVLINK_MSG_ID_STATUSTEXT,))
    return UdpEndpoint((DEFAULT_HOST, 0), src_system=system_id, decode_ids=(mavlink.MAVLINK_MSG_ID_STATUSTEXT,),
                       signing_key=signing_key, accept_unsigned=lambda msgid: False)


class CompanionLoop:
    """Serve ``core`` over ``plant_link`` and ``gcs_link`` (None: no ground stations).

    Build the core with ``plant_mav=plant_link.mav``, ``gcs_mav=gcs_link.mav`` and
    ``gcs_push_to=gcs_link.push_to`` (:meth:`build` does), so that what it packs carries the
    endpoints' identity, sequence numbers and signing.

    Parameters
    ----------
    gcs_budget_fraction : share of each control period's slack (module docstring, The
        budget) the ground stations get, input and paced output together.
    gcs_budget_floor_s, gcs_budget_ceiling_s : s, bounds of that budget.

    Attributes (figures; :meth:`reset_figures` starts them again)
    -------------------------------------------------------------
    worst_control_lateness_s : s, the largest arrival-to-answer time (module docstring).
    worst_lateness_cpu_s : s of this thread's CPU time within that worst one: the rest of
        it the loop was not running (the OS gave the CPU to other work).
    worst_control_busy_s : s, the most CPU time this thread spent between a state's
        arrival and its answer (what the loop's own work, ground stations included, can
        delay an answer by).
    worst_answer_gap_s : s, the largest wall time between two answers to the plant
        (gaps longer than the core's ``silence_s`` are silences and not counted).
    answers : batches of states answered (lateness samples).
    gcs_datagrams : ground-station datagrams read.
    gcs_budget_cuts : passes whose ground-station input stopped on the budget with more
        datagrams possibly waiting.
    gcs_oversize : ground-station datagrams dropped unparsed for their size.
    """

    def __init__(self, core: CompanionCore, plant_link: UdpEndpoint, gcs_link: UdpEndpoint | None = None,
                 wall_clock: Callable[[], float] = time.monotonic, *, gcs_budget_fraction: float = 0.5,
                 gcs_budget_floor_s: float = 1e-4, gcs_budget_ceiling_s: float = 2e-3):
        if not (0.0 < gcs_budget_fraction <= 1.0 and 0.0 < gcs_budget_floor_s <= gcs_budget_ceiling_s):
            raise ValueError("the ground-station budget needs 0 < fraction <= 1 and 0 < floor <= ceiling")
        self.core = core
        self.plant_link = plant_link
        self.gcs_link = gcs_link
        self._wall = wall_clock
        self._poller = Poller([plant_link] if gcs_link is None else [plant_link, gcs_link])
        self.gcs_budget_fraction = gcs_budget_fraction
        self.gcs_budget_floor_s = gcs_budget_floor_s
        self.gcs_budget_ceiling_s = gcs_budget_ceiling_s
        self.state_interval_s: float | None = None  # filtered wall interval between states
        self.control_cpu_s: float | None = None  # filtered CPU time of one state's control step
        self._behind = False  # the last batch held more than one new state
        # (wall s, thread CPU s) when the plant socket was last known empty.
        self._plant_clear: tuple[float, float] | None = None
        self._last_answer: float | None = None
        # This control period's ground-station spending (s): input, paced output.
        self._period_start = wall_clock()
        self._in_spent = 0.0
        self._out_spent = 0.0
        # What the last report to the core of the ground stations' backlog said (waiting);
        # True before any, so that the first pass reports.
        self._backlog_reported = True
        self.reset_figures()

    @classmethod
    def build(cls, vehicle, airframe, controller_name: str | None = None, *, plant_link: UdpEndpoint,
              plant_address, gcs_link: UdpEndpoint | None = None,
              wall_clock: Callable[[], float] = time.monotonic, loop_options: dict | None = None,
              **core_options) -> CompanionLoop:
        """The core (``core_options`` are :class:`CompanionCore`'s) wired to these links;
        ``loop_options`` are this class's keyword options."""
        core = CompanionCore(vehicle, airframe, controller_name, plant_address=plant_address,
                             plant_mav=plant_link.mav,
                             gcs_mav=None if gcs_link is None else gcs_link.mav,
                             gcs_push_to=() if gcs_link is None else gcs_link.push_to,
                             start_wall_s=wall_clock(), **core_options)
        return cls(core, plant_link, gcs_link, wall_clock, **(loop_options or {}))

    # --- figures ------------------------------------------------------------------------

    def reset_figures(self) -> None:
        """Start the lateness and ground-station figures again (e.g. when a measurement begins)."""
        self.worst_control_lateness_s = 0.0
        self.worst_lateness_cpu_s = 0.0
        self.worst_control_busy_s = 0.0
        self.worst_answer_gap_s = 0.0
        self.answers = 0
        self.gcs_datagrams = 0
        self.gcs_budget_cuts = 0
        self.gcs_oversize = 0
        self._histogram = [0] * (_HISTOGRAM_BINS + 1)

    def lateness_quantile_s(self, q: float) -> float:
        """The ``q`` quantile (0..1) of the lateness since the figures began, to the
        histogram's 0.1 ms (the upper edge of its bin; 0 without samples)."""
        total = sum(self._histogram)
        if total == 0:
            return 0.0
        rank, seen = q * total, 0
        for k, n in enumerate(self._histogram):
            seen += n
            if seen >= rank and n:
                return (k + 1) * _HISTOGRAM_BIN_S
        return (_HISTOGRAM_BINS + 1) * _HISTOGRAM_BIN_S

    @property
    def gcs_budget_s(self) -> float:
        """The ground stations' budget per control period now (s), input and output."""
        interval = self.state_interval_s
        if interval is None or self.core.plant_silent:
            return self.gcs_budget_ceiling_s
        if self._behind:
            return self.gcs_budget_floor_s
        slack = interval - (self.control_cpu_s or 0.0)
        return min(self.gcs_budget_ceiling_s, max(self.gcs_budget_floor_s, self.gcs_budget_fraction * slack))

    # --- the loop -----------------------------------------------------------------------

    def run(self, should_stop: Callable[[], bool], max_wait_s: float = 0.05) -> None:
        """Serve both links until ``should_stop()`` (checked at least every ``max_wait_s``)."""
        freeze_startup_objects()
        while not should_stop():
            self.run_once(max_wait_s)

    def run_once(self, max_wait_s: float = 0.05) -> None:
        """One pass (module docstring): the plant (waiting at most ``max_wait_s`` when
        nothing is due), the ground stations within the period's budget, paced output,
        timers."""
        core = self.core
        gcs = self.gcs_link
        wall = self._wall()
        first = self.plant_link.receive_nowait()  # a read, not a look and then a read
        if first is not None:
            self._drain_plant(self._plant_clear, first)  # it came while the loop was busy
        else:
            budget = self._budget_left(wall)
            due = core.next_timer_wall_s
            if gcs is not None and budget[1] > 0.0:
                paced = core.next_paced_wall_s(wall)
                if paced is not None:
                    due = min(due, paced)
            if gcs is not None and min(budget) <= 0.0 and core.plant_silent:
                due = min(due, self._period_start + self._silent_period_s)  # the next budget
            timeout = min(max_wait_s, max(0.0, due - wall))
            if gcs is not None and budget[0] > 0.0:
                plant_ready = self.plant_link in self._poller.wait(timeout)
            else:  # the period's input budget is spent: ground stations wait in the buffer
                plant_ready = self.plant_link.wait(timeout)
            woke = (self._wall(), _cpu())
            # Empty at ``wall``; the thread's CPU clock moved by the budget's arithmetic and
            # the poll only since, so the wake-up's reading stands for it (a system call less).
            self._plant_clear = (wall, woke[1])
            if plant_ready:
                self._drain_plant(woke)  # it woke the poll (or came with what did)
            else:
                self._plant_clear = woke
        if gcs is not None:
            start = self._wall()
            budget_in, budget_out = self._budget_left(start)
            if budget_in > 0.0:
                self._serve_gcs(gcs, start + budget_in)
                now = self._wall()
                self._in_spent += now - start
                start = now
            if budget_out > 0.0:
                self._send_paced(start + budget_out)
                self._out_spent += self._wall() - start
        self._send(core.tick(self._wall(), release=gcs is None))

    @property
    def _silent_period_s(self) -> float:
        return 4.0 * self.gcs_budget_ceiling_s

    def _budget_left(self, wall: float) -> tuple[float, float]:
        """(input, output) budget (s) left in this control period."""
        if self.core.plant_silent and wall - self._period_start >= self._silent_period_s:
            self._new_period(wall)  # no states to time periods by: the ceiling's own rhythm
        half = 0.5 * self.gcs_budget_s
        return half - self._in_spent, half - self._out_spent

    def _new_period(self, wall: float) -> None:
        self._period_start = wall
        self._in_spent = self._out_spent = 0.0

    def _plant_waits(self) -> bool:
        """Look at the plant socket; True if a datagram waits (else note it was empty)."""
        if self.plant_link.wait(0.0):
            return True
        self._plant_clear = (self._wall(), _cpu())
        return False

    def _drain_plant(self, arrived_after: tuple[float, float] | None,
                     first: tuple[list[Packet], Address] | None = None) -> None:
        """Everything waiting on the plant link (after ``first``, the datagram already read,
        if any), to the core at once (its backlog rule needs the whole batch); the answers
        go out first, then the lateness is taken."""
        datagrams = [] if first is None else [first[0]]
        emptied: tuple[float, float] | None = None
        plant = self.plant_link
        for _ in range(_MAX_DATAGRAMS_PER_PASS - len(datagrams)):
            # A look (poll) before each read: an empty socket costs half as much that way as
            # a read that fails, and in lockstep the socket is empty after the first.
            got = plant.receive_nowait() if plant.wait(0.0) else None
            if got is None:
                emptied = (self._wall(), _cpu())
                break
            datagrams.append(got[0])
        else:
            arrived_after = None  # more may wait: not known empty
        if emptied is not None:
            self._plant_clear = emptied
        if not datagrams:
            return
        # The CPU clock is a system call: the one that found the socket empty starts the
        # control step's cost, and the one taken with the answer ends it unless telemetry
        # went out after it.
        cpu0 = _cpu() if emptied is None else emptied[1]
        sends = self.core.on_plant(datagrams, self._wall())
        answered = 0
        for data, address, link in sends:
            if link is not Link.PLANT:
                break
            self.plant_link.send_bytes(data, address)
            answered += 1
        cpu1 = 0.0
        if answered:
            cpu1 = _cpu()
            self._measure(self._wall(), cpu1, arrived_after, answered)
        if answered < len(sends):
            self._send(sends[answered:])
            cpu1 = _cpu()
        if answered:
            per_state = (cpu1 - cpu0) / answered
            cost = self.control_cpu_s
            self.control_cpu_s = per_state if cost is None else cost + _INTERVAL_GAIN * (per_state - cost)

    def _measure(self, sent: float, sent_cpu: float, arrived_after: tuple[float, float] | None,
                 answered: int) -> None:
        last, self._last_answer = self._last_answer, sent
        self._new_period(sent)
        self._behind = answered > 1
        if arrived_after is not None:
            lateness = max(0.0, sent - arrived_after[0])
            self.answers += 1
            if lateness > self.worst_control_lateness_s:
                self.worst_control_lateness_s = lateness
                self.worst_lateness_cpu_s = max(0.0, sent_cpu - arrived_after[1])
            self.worst_control_busy_s = max(self.worst_control_busy_s, sent_cpu - arrived_after[1])
            self._histogram[min(_HISTOGRAM_BINS, int(lateness / _HISTOGRAM_BIN_S))] += 1
        if last is not None:
            gap = sent - last
            if gap <= self.core.silence_s:
                self.worst_answer_gap_s = max(self.worst_answer_gap_s, gap)
            if gap <= _MAX_INTERVAL_S:
                per_state = gap / answered
                interval = self.state_interval_s
                self.state_interval_s = per_state if interval is None else (
                    interval + _INTERVAL_GAIN * (per_state - interval))

    def _serve_gcs(self, link: UdpEndpoint, deadline: float) -> None:
        """Ground-station datagrams, one by one, until ``deadline``, an empty socket or a
        plant datagram waiting; then tell the core whether some were left waiting."""
        core = self.core
        shed = 0
        read = False
        while True:
            # A look first: an empty socket (every pass without ground-station traffic) costs
            # half as much as a read that fails.
            got = link.receive_bytes_nowait() if read or link.wait(0.0) else None
            if got is None:
                if read or self._backlog_reported:
                    # (Nothing read since a report of no backlog: the core's flood meter has
                    # nothing to hear, and the call is skipped.)
                    self._send(core.gcs_backlog(False, self._wall()))
                    self._backlog_reported = False
                return
            read = True
            data, address = got
            self.gcs_datagrams += 1
            if not core.gcs_admit(address, self._wall()):
                # Shed (a flooding source had its share; counted by the core): a read and a
                # look-up, so the plant is looked at only every few of them.
                shed += 1
                if shed % _SHED_PER_LOOK == 0 and self._plant_waits():
                    break
                if self._wall() >= deadline:
                    self.gcs_budget_cuts += 1
                    break
                continue
            if len(data) > MAX_GCS_DATAGRAM_BYTES:
                self.gcs_oversize += 1
                self._send(core.on_gcs([], address, self._wall()))  # still counted by the flood meter
            else:
                self._send(core.on_gcs(link.parse(data, address), address, self._wall()))
                events = link.pop_signing_events()
                if events:
                    self._send(core.on_signing_events(events, self._wall()))
            if self._plant_waits():
                break
            if self._wall() >= deadline:
                self.gcs_budget_cuts += 1
                break
        waiting = link.wait(0.0)
        self._send(core.gcs_backlog(waiting, self._wall()))
        self._backlog_reported = waiting

    def _send_paced(self, deadline: float) -> None:
        core = self.core
        if core.next_paced_wall_s(self._wall()) is None:
            return  # nothing waits for bandwidth (paced would send nothing)
        while True:
            sends = core.paced(self._wall(), _PACED_CHUNK)
            if not sends:
                return
            self._send(sends)
            if self._plant_waits() or self._wall() >= deadline:
                return

    def _send(self, sends: list[Send]) -> None:
        for data, address, link in sends:
            if link is Link.PLANT:
                self.plant_link.send_bytes(data, address)
            elif self.gcs_link is not None:  # the core sends to ground stations only with one
                self.gcs_link.send_bytes(data, address)
