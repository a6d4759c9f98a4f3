"""The lockstep over UDP: the sim's end is a server (default 127.0.0.1:9002), the firmware's a client.

Frames are the dialect's QS_HARNESS_SENSORS and QS_HARNESS_ACTUATORS, MAVLink 2, one per datagram, or a
hold window's sensor frames in one (`post_many`, `exchange_many`: up to WINDOW_FRAMES messages one after
another, which the firmware end runs in one call when they are all new and in order, else frame by
frame); the fix crosses in NED. What the protocol guarantees, on a lossy, duplicating, reordering link:

- The sim resends a frame that got no answer within `timeout_s` (counted as `resent`). It waits as long as
  it takes, saying every few seconds that it waits; it never gives up on its own.
- The firmware answers a repeated frame with its cached answer and does not run it twice, so a resend
  cannot advance the firmware. A frame older than the last one is ignored (`stale`).
- Answers to a frame already answered are `duplicates`; answers to an older frame are `stale`.
- The sim's run number (`sim_boot`) and time travel on every frame: when the number changes, or a new
  frame is earlier than the last one, the sim restarted and the firmware reboots (`on_restart`).
- Lookahead (harness.lockstep): frames before the last answer's `hold_us` are sent without waiting;
  the firmware end takes frames strictly in order (one after a gap waits for the missing one's resend)
  and answers repeats from a cache of its last answers; the sim resends everything unanswered, in order.
- Answers are cumulative: the firmware runs frames strictly in order, so its answer to a frame says that
  every earlier one ran too. It sends no datagram for a frame before the hold it last promised that
  leaves the outputs as promised (a frame the sim does not wait on, while both ends agree on the hold);
  the sim takes the next answer as the answer to all of them. A resent frame is answered from the cache,
  as before. Should the ends disagree (a firmware restarted mid-run promises from its own boot), the
  frame the sim waits on times out once and its resend is answered from the cache.
- The firmware says hello (a HEARTBEAT) until frames come, so a sim started later, or restarted, learns
  where it is.
- Pairing (harness.pairing): given a token, the firmware's hello is a QS_HARNESS_PAIR challenge instead;
  the sim answers with its proof and a challenge of its own, and sends frames only to the address whose
  answer proves the token too. A firmware with a token serves only the frames of the run whose sim proved
  it. Without a token on either end, the hello is the HEARTBEAT and whoever says it first is served.

Only the peer is heard (docs/processes.md, "Who may speak"). The firmware's socket is connected to the sim's
address, so the kernel hands it nothing from anyone else. The sim draws a random `nonce` per run and
sends it in every frame; it takes the first firmware whose answer echoes it as its peer and, from then on,
hears nobody else: another sender's datagrams are counted (`foreign`) and dropped, never acted on. Only
when its firmware has been silent for `rebind_s` does a new firmware's hello move the stream (a firmware
restarted on a new port). Every frame is range-checked as the hardware bounds it (harness.frames); one
that fails is counted (`refused`), logged once per cause, and dropped.

`loss` drops that fraction of each end's outgoing datagrams (seeded), to test all of the above.
"""

from __future__ import annotations

import logging
import random
import re
import secrets
import select
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from harness.codec import WINDOW_FRAMES, ActuatorMessage, Framer, SensorMessage, SensorWindow, parse_window
from harness.codec import parse as codec_parse
from harness.frames import ActuatorFrame, SensorFrame, actuator_fault, sensor_fault
from harness.options import HARNESS_PORT
from harness.pairing import FirmwareSide, Pairing, SimSide, is_pair_step, pair_message, said
from mavdialect import mavlink
from mavdialect.receiver import parse_datagram
from mavdialect.wire import SIM, VEHICLE

log = logging.getLogger(__name__)

ANSWER_CACHE = 64  # answers the firmware end keeps for resends: more than the frames in flight
SAID = 64  # addresses an end names in its log; past that, one line says more came


@dataclass
class LinkStats:
    frames: int = 0  # frames answered
    resent: int = 0
    duplicates: int = 0
    stale: int = 0
    dropped: int = 0  # datagrams this end's loss injection dropped
    bad: int = 0  # datagrams that were not a frame of ours
    waits: int = 0  # times the sim said it was waiting for the firmware
    restarts: int = 0  # firmware end: sim restarts seen
    foreign: int = 0  # datagrams from a sender that is not the peer, or without this run's nonce
    refused: int = 0  # frames outside what the hardware can send (harness.frames): dropped
    sent: int = 0  # datagrams this end sent (with those its loss injection dropped)
    unpaired: int = 0  # hellos, answers and frames of a peer that has not proven the token: not served

    def as_dict(self) -> dict[str, int]:
        return {"frames": self.frames, "resent": self.resent, "duplicates": self.duplicates,
                "stale": self.stale, "dropped": self.dropped, "bad": self.bad, "waits": self.waits,
                "restarts": self.restarts, "foreign": self.foreign, "refused": self.refused,
                "sent": self.sent, "unpaired": self.unpaired}


class _Endpoint:
    def __init__(self, sock: socket.socket, sysid: int, compid: int, loss: float, seed: int) -> None:
        if not (0.0 <= loss < 1.0):
            raise ValueError(f"loss must be in [0, 1), got {loss}")
        self.sock = sock
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.framer = Framer(sysid, compid)
        self.loss = loss
        self._rng = random.Random(seed)
        self.stats = LinkStats()
        self._said: set[str] = set()  # the causes of refusal already logged
        self._named: set[tuple[str, tuple[str, int] | None]] = set()  # (what, who) already logged

    def _refuse(self, why: str, addr: tuple[str, int] | None) -> None:
        """A frame that fails its check: counted, logged once per cause, dropped."""
        self.stats.refused += 1
        key = re.sub(r"-?\d[\d.e+-]*", "N", why)  # the cause: the text without its numbers
        if key not in self._said:
            self._said.add(key)
            log.warning("refused a harness frame from %s: %s (counted in 'refused'; said once)", addr, why)

    def _unpaired(self, what: str, addr: tuple[str, int] | None, text: str) -> None:
        """A peer that has not proven the token: counted, and named in the log once per address and cause
        (SAID addresses at most, then once that more came)."""
        self.stats.unpaired += 1
        key = (what, addr)
        if key in self._named:
            return
        if len(self._named) < SAID:
            self._named.add(key)
            log.warning("%s", text)
        elif ("more", None) not in self._named:
            self._named.add(("more", None))
            log.warning("more senders failed the pairing: counted in 'unpaired', no longer named")

    def _send(self, msg: mavlink.MAVLink_message | bytes, addr: tuple[str, int] | None) -> None:
        buf = msg if isinstance(msg, bytes) else msg.pack(self.mav)
        self.stats.sent += 1
        if self.loss and self._rng.random() < self.loss:
            self.stats.dropped += 1
            return
        try:
            if addr is None:
                self.sock.send(buf)  # a connected socket
            else:
                self.sock.sendto(buf, addr)
        except OSError as e:  # e.g. the peer's port closed (ICMP unreachable on some systems)
            log.debug("send to %s failed: %s", addr, e)

    def _recv(self, timeout: float) -> tuple[Any, tuple[str, int] | None]:
        """One datagram within `timeout` seconds, decoded: a harness message (SensorMessage,
        ActuatorMessage) or a window of sensor frames (SensorWindow) by the fast codec, anything else as a
        pymavlink message; (None, None) on timeout. Each datagram is parsed on its own: it holds whole
        frames, and nothing of one carries into the next."""
        try:
            data, addr = self.sock.recvfrom(2048)  # often already there: no select needed
        except BlockingIOError:
            if timeout <= 0.0:  # a poll: nothing there now (a select would only ask again)
                return None, None
            r, _, _ = select.select([self.sock], [], [], timeout)
            if not r:
                return None, None
            try:
                data, addr = self.sock.recvfrom(2048)
            except OSError:
                return None, None
        except OSError:
            return None, None
        fast = codec_parse(data)
        if fast is not None:
            return fast, addr
        window = parse_window(data)
        if window is not None:
            return window, addr
        msgs = parse_datagram(self.mav, data)
        if not msgs:
            self.stats.bad += 1
            return None, addr
        return msgs[0], addr

    def close(self) -> None:
        self.sock.close()


def _nonce() -> int:
    return secrets.randbits(32) or 1  # 0 is what a peer without the field sends


class UdpSimEnd(_Endpoint):
    """The sim's end: a `Transport` for `Lockstep`, bound to host:port."""

    def __init__(self, host: str = "127.0.0.1", port: int = HARNESS_PORT, timeout_s: float = 0.005,
                 loss: float = 0.0, seed: int = 1, sim_boot: int | None = None,
                 say_every_s: float = 5.0, rebind_s: float = 2.0, pairing: Pairing | None = None) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((host, port))
        sock.setblocking(False)
        super().__init__(sock, SIM.sysid, SIM.compid, loss, seed)
        self.pairing = pairing
        self.address = sock.getsockname()
        self.timeout_s = timeout_s
        self.say_every_s = say_every_s
        self.rebind_s = rebind_s
        self.fw_addr: tuple[str, int] | None = None  # the peer: the firmware that answered with the nonce
        self._to: tuple[str, int] | None = None  # where frames go: the peer, or a firmware that said hello
        self._heard = -1e9  # when the peer last answered (wall clock)
        self._wait_start = -1e9  # when the sim began to wait for the answers outstanding
        self.sim_boot = (sim_boot if sim_boot is not None else int(time.time() * 1000)) & 0xFFFF
        self.nonce = _nonce()
        self.challenges = SimSide(pairing, self.nonce) if pairing is not None else None
        self.fw_boot: int | None = None
        self.connected = False
        self.stop: Callable[[], bool] = lambda: False  # the sim's shutdown flag: stop waiting when true
        self.on_fw_reboot: Callable[[int], None] = lambda boot: None
        self._outstanding: dict[int, tuple[int, bytes]] = {}  # seq: (time, datagram), sent, unanswered
        self._unsent: set[int] = set()  # of those, the ones held until the firmware was found

    def _encode(self, frame: SensorFrame) -> bytes:
        return self.framer.sensors(frame, self.sim_boot, self.nonce)

    def post(self, frame: SensorFrame) -> None:
        """Send a frame whose answer the sim does not wait for (lookahead); a later exchange collects it."""
        self.post_many((frame,))

    def post_many(self, frames: Sequence[SensorFrame]) -> None:
        """Send frames whose answers the sim does not wait for, in datagrams of up to WINDOW_FRAMES frames
        (a window wakes the firmware once); held until the firmware is found."""
        bufs = []
        for f in frames:
            buf = self._encode(f)
            self._outstanding[f.seq] = (f.time_us, buf)
            bufs.append(buf)
        if self._to is None:
            self._unsent.update(f.seq for f in frames)
            return
        self._send_joined(bufs)

    def exchange_many(self, frames: Sequence[SensorFrame]) -> ActuatorFrame | None:
        self.post_many(frames)
        return self._wait(frames[-1].seq, frames[-1].time_us)

    def _send_joined(self, bufs: Sequence[bytes]) -> None:
        for i in range(0, len(bufs), WINDOW_FRAMES):
            self._send(b"".join(bufs[i:i + WINDOW_FRAMES]), self._to)

    def flush(self) -> bool:
        """Collect the answers still outstanding (the end of a run); False if the link stopped first."""
        if not self._outstanding:
            return True
        seq = max(self._outstanding)
        self._wait(seq)
        return not self._outstanding

    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
        """Send the frame, then wait for its answer and every outstanding one; resend (in order) what
        is unanswered after the timeout."""
        self.post(frame)
        return self._wait(frame.seq, frame.time_us)

    @property
    def pairing_said(self) -> str:
        return said(self.pairing, "the first firmware to say hello is served")

    def _may_take(self, addr: tuple[str, int]) -> bool:
        """Whether a firmware at `addr` may have the stream: the sim has no peer, the address is its own,
        or its peer has been silent for rebind_s while the sim waited (a firmware restarted on a new port)."""
        return self.fw_addr is None or addr in (self.fw_addr, self._to) or \
            time.monotonic() - max(self._heard, self._wait_start) >= self.rebind_s

    def _contact(self, m: Any, addr: tuple[str, int]) -> bool | None:
        """A firmware's hello, or a step of the pairing, from an address that is not the peer's stream.
        True if frames now go there; False if it was a step the pairing answered or refused (counted in
        `unpaired`); None if it was neither, or a hello while the peer answers: the caller counts a stray
        datagram."""
        if isinstance(m, SensorMessage | ActuatorMessage | SensorWindow):
            return None
        kind = m.get_type()
        if kind == "QS_HARNESS_PAIR":
            if self.pairing is None:  # an open sim takes a pairing firmware's hello as a hello
                return True if m.stage == mavlink.QS_PAIR_STAGE_HELLO and self._take(addr, "says hello") \
                    else None
            return self._pair_step(m, addr)
        if kind != "HEARTBEAT" or (m.get_srcSystem(), m.get_srcComponent()) != VEHICLE:
            return None
        if self.pairing is not None:
            self._unpaired("hello", addr, f"a firmware at {addr[0]}:{addr[1]} says hello without pairing: "
                           f"not served (this sim pairs by token: give the firmware the same one)")
            return False
        return True if self._take(addr, "says hello") else None

    def _take(self, addr: tuple[str, int], how: str) -> bool:
        if not self._may_take(addr):
            return False  # the peer answers, or the sim has not waited long for it: nobody takes the stream
        if addr != self._to:
            log.info("a firmware %s from %s:%d", how, addr[0], addr[1])
            self._to = addr
        return True

    def _pair_step(self, m: Any, addr: tuple[str, int]) -> bool | None:
        """HELLO: answer with the sim's proof and challenge. PROOF: frames go there if it proves the token
        against the challenge sent to that address."""
        assert self.challenges is not None
        if m.stage == mavlink.QS_PAIR_STAGE_HELLO:
            if not self._may_take(addr):
                return None  # the peer answers: nobody else is challenged
            mine, proof = self.challenges.hello(addr, bytes(m.challenge))
            self._send(pair_message(mavlink.QS_PAIR_STAGE_CHALLENGE, self.nonce, mine, proof), addr)
            return False
        if m.stage != mavlink.QS_PAIR_STAGE_PROOF:
            self._unpaired("stage", addr, f"{addr[0]}:{addr[1]} sent a pairing message of stage {m.stage} to "
                           f"the sim: ignored")
            return False
        proves = self.challenges.proves(addr, bytes(m.proof))
        if proves is None and addr == self._to:
            return False  # the firmware served answers a challenge of before: nothing to do
        if not proves:
            self._unpaired("proof", addr, f"a firmware at {addr[0]}:{addr[1]} failed the pairing (its proof "
                           f"does not match this run's token): not served")
            return False
        return True if self._take(addr, "proved the token") else None

    def _wait(self, want: int, t_us: int = 0) -> ActuatorFrame | None:
        out = self._outstanding
        last_say = self._wait_start = time.monotonic()
        got: ActuatorFrame | None = None
        while not self.stop():
            deadline = time.monotonic() + (self.timeout_s if self._to is not None else 0.2)
            while out:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                m, addr = self._recv(left)
                if m is None or addr is None:
                    continue
                if addr != self.fw_addr or is_pair_step(m):
                    if addr == self._to and isinstance(m, ActuatorMessage) and m.nonce == self.nonce:
                        pass  # the firmware that said hello answers: it becomes the peer below
                    else:
                        took = self._contact(m, addr)
                        if took:
                            break  # send the outstanding frames there now
                        if took is None:
                            self.stats.foreign += 1  # not the firmware: a stray sender takes nothing
                        continue
                if not isinstance(m, ActuatorMessage):
                    continue
                if m.nonce != self.nonce:
                    self.stats.foreign += 1  # an answer to another run's frames
                    continue
                seq = m.frame.seq
                sent = out.get(seq)
                if sent is not None:
                    why = actuator_fault(m.frame, sent[0])
                    if why:
                        self._refuse(why, addr)
                        continue
                if addr != self.fw_addr:
                    log.info("firmware at %s:%d", addr[0], addr[1])
                    self.fw_addr = addr
                self._to = addr
                self._heard = time.monotonic()
                fw_boot = m.fw_boot
                if self.fw_boot is not None and fw_boot != self.fw_boot:
                    log.warning("the firmware rebooted (boot %d -> %d)", self.fw_boot, fw_boot)
                    self.on_fw_reboot(fw_boot)
                self.fw_boot = fw_boot
                if sent is not None:  # cumulative: every frame up to it ran
                    if seq >= max(out):  # all those outstanding: the usual answer
                        self.stats.frames += len(out)
                        self._unsent.difference_update(out)
                        out.clear()
                    else:
                        for done in [k for k in out if k <= seq]:
                            del out[done]
                            self._unsent.discard(done)
                            self.stats.frames += 1
                    self.connected = True
                    if seq == want:
                        got = m.frame
                elif seq <= want:
                    self.stats.duplicates += 1  # answered already: a resend's second answer
                else:
                    self.stats.stale += 1  # from a frame numbering we no longer run
            if not out:
                return got
            if self._to is not None:  # go back N: everything unanswered, in order
                for seq in out:
                    if seq in self._unsent:
                        self._unsent.discard(seq)
                    else:
                        self.stats.resent += 1
                self._send_joined([buf for _, buf in out.values()])
            now = time.monotonic()
            if now - last_say >= self.say_every_s:
                self.connected = False
                self.stats.waits += 1
                log.warning("waiting for the firmware on udp %s:%d (frame %d at %.3f s unanswered)",
                            self.address[0], self.address[1], want, t_us / 1e6)
                last_say = now
        return None


class UdpFirmwareEnd(_Endpoint):
    """The firmware's end: receives frames from the sim at host:port and answers them with `on_frame`.

    Its socket is connected to the sim's address: nothing from any other sender reaches it."""

    def __init__(self, on_frame: Callable[[SensorFrame], ActuatorFrame], host: str = "127.0.0.1",
                 port: int = HARNESS_PORT, loss: float = 0.0, seed: int = 2,
                 hello_every_s: float = 0.5, pairing: Pairing | None = None) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.connect((socket.gethostbyname(host), port))  # binds to the interface that reaches the sim
        sock.setblocking(False)
        super().__init__(sock, VEHICLE.sysid, VEHICLE.compid, loss, seed)
        self.pairing = pairing
        self.hellos = FirmwareSide(pairing) if pairing is not None else None
        self.sim_addr = sock.getpeername()
        self.on_frame = on_frame
        self.on_restart: Callable[[str], None] = lambda why: None
        # after an answer is sent: the work that can wait until then (the firmware's vehicle link, its
        # radio), off the path the sim waits on
        self.after_answer: Callable[[], object] = lambda: None
        # a window's frames in one call (quadsitl-fw's `FirmwareHost.answer_window`), an answer each, then
        # the work after them; None: frame by frame
        self.on_window: Callable[[Sequence[SensorFrame]], Sequence[ActuatorFrame]] | None = None
        self.after_window: Callable[[], object] = lambda: None
        self.fw_boot = 0
        self.hello_every_s = hello_every_s
        self._last_hello = -1e9
        self._last_rx = -1e9
        self._sim_boot: int | None = None
        self._nonce: int | None = None
        self._last_seq = 0
        self._last_time = -1
        # the last ANSWER_CACHE answers (with the boot number and nonce they carry), for resent frames:
        # framed when one is resent, most are never needed
        self._answers: dict[int, tuple[ActuatorFrame, int, int]] = {}
        self._latest: ActuatorFrame | None = None
        # the answer to the last frame the sim waited on: its outputs hold until its hold_us
        self._promised: ActuatorFrame | None = None

    @property
    def pairing_said(self) -> str:
        return said(self.pairing, "any sim on that port is served")

    def hello(self) -> None:
        """Serve me: a HEARTBEAT, or with a token a pairing challenge."""
        if self.hellos is not None:
            self._send(pair_message(mavlink.QS_PAIR_STAGE_HELLO, 0, self.hellos.hello(), bytes(16)), None)
        else:
            hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                                   0, 0, mavlink.MAV_STATE_BOOT, 3)
            self._send(hb, None)
        self._last_hello = time.monotonic()

    def _sim_proves(self, m: Any) -> None:
        """The sim's answer to a hello: if it proves the token, its run is served and it gets ours."""
        assert self.hellos is not None
        was = self.hellos.proven
        proof = self.hellos.answer(bytes(m.challenge), bytes(m.proof), m.nonce)
        if proof is not None:
            if was != m.nonce:
                log.info("the sim proved the token (run nonce %08x)", m.nonce)
            self._send(pair_message(mavlink.QS_PAIR_STAGE_PROOF, 0, bytes(16), proof), None)
            return
        self._unpaired("sim-proof", self.sim_addr, f"the sim at {self.sim_addr[0]}:{self.sim_addr[1]} failed "
                       f"the pairing (its proof does not match this firmware's token): not served")

    def _run_proven(self, m: SensorMessage | SensorWindow) -> bool:
        """Whether a frame (or every frame of a window) is of the run whose sim proved the token."""
        msgs = m.messages if isinstance(m, SensorWindow) else (m,)
        proven = self.hellos.proven if self.hellos is not None else None
        if proven is not None and all(one.nonce == proven for one in msgs):
            return True
        self._unpaired("frames", self.sim_addr, f"frames from {self.sim_addr[0]}:{self.sim_addr[1]} of a run "
                       f"whose sim has not proven the token: not served (is the sim started without it?)")
        return False

    def poll(self, timeout: float) -> bool:
        """Serve at most one datagram within `timeout` seconds; True if a frame was answered."""
        now = time.monotonic()
        if now - self._last_rx > self.hello_every_s and now - self._last_hello > self.hello_every_s:
            self.hello()
        m, addr = self._recv(timeout)
        if m is None:
            return False
        if addr != self.sim_addr:  # the kernel filters a connected socket; this says so in the code too
            self.stats.foreign += 1
            return False
        if not isinstance(m, SensorMessage | SensorWindow):
            if self.pairing is not None and is_pair_step(m) and m.stage == mavlink.QS_PAIR_STAGE_CHALLENGE:
                self._sim_proves(m)
            return False
        if self.pairing is not None and not self._run_proven(m):
            return False
        if isinstance(m, SensorWindow):
            if self.on_window is not None and self._in_order(m.messages):
                return self._serve_window(m.messages)
            served = False  # a resend, a restart, a refusal among them: frame by frame
            for one in m.messages:
                served = self._serve(one) or served
            return served
        return self._serve(m)

    def _serve(self, m: SensorMessage) -> bool:
        """One frame from the sim: run, answered from the cache, or refused; True if it ran."""
        frame, sim_boot, nonce = m.frame, m.sim_boot, m.nonce
        why = sensor_fault(frame)
        if why:
            self._refuse(why, self.sim_addr)
            return False
        self._last_rx = time.monotonic()
        t, seq = frame.time_us, frame.seq
        restarted = ""
        if self._nonce is not None and (sim_boot, nonce) != (self._sim_boot, self._nonce):
            restarted = f"the sim restarted (run {self._sim_boot} -> {sim_boot})"
        elif t < self._last_time and seq > self._last_seq:  # a new frame, earlier: not a resend
            restarted = f"sim time went backwards ({self._last_time} -> {t} us)"
        if restarted:
            self.stats.restarts += 1
            self.fw_boot = (self.fw_boot + 1) & 0xFFFF
            self._last_seq, self._last_time = 0, -1
            self._answers.clear()
            self._latest = self._promised = None
            self.on_restart(restarted)
        self._sim_boot, self._nonce = sim_boot, nonce
        if seq <= self._last_seq:
            cached = self._answers.get(seq)
            if cached is not None:
                self.stats.duplicates += 1
                ans, boot, was = cached  # a resend: the same answer, the firmware not run twice
                self._send(self.framer.actuators(_numbered(ans, seq, t), boot, was), None)
            elif self._latest is not None:
                # older than anything this end has run (it started after the sim did): the sim still
                # waits for it, so it gets the outputs as they are, without running the firmware
                self.stats.stale += 1
                self._send(self.framer.actuators(_numbered(self._latest, seq, t), self.fw_boot, nonce), None)
            return False
        if seq != self._last_seq + 1 and self._last_seq:
            self.stats.stale += 1  # a frame before it was lost: it comes again, then this one
            return False
        self._answered(seq, t, self.on_frame(frame), nonce)
        self.after_answer()
        return True

    def _in_order(self, msgs: Sequence[SensorMessage]) -> bool:
        """Whether a window's frames are all new, in order, of this run and within bounds: then they run
        in one call (`on_window`), as `_serve` would run them one by one."""
        if self._nonce is None or not self._last_seq:
            return False
        seq, t, run = self._last_seq, self._last_time, (self._sim_boot, self._nonce)
        for m in msgs:
            f = m.frame
            if f.seq != seq + 1 or f.time_us < t or (m.sim_boot, m.nonce) != run or sensor_fault(f):
                return False
            seq, t = f.seq, f.time_us
        return True

    def _serve_window(self, msgs: Sequence[SensorMessage]) -> bool:
        self._last_rx = time.monotonic()
        assert self.on_window is not None
        frames = [m.frame for m in msgs]
        answers = self.on_window(frames)
        nonce = self._nonce or 0
        promised, held, last = self._promised, answers[-2], frames[-1]
        if promised is not None and answers[0] is held and frames[-2].time_us < promised.hold_us \
                and (held.duty, held.apply_us) == (promised.duty, promised.apply_us):
            # the usual window: its frames before the tick share the promised outputs (one answer), so
            # only the last frame's answer goes, and the sim waits on it: it goes first, the cache after
            self._answered(last.seq, last.time_us, answers[-1], nonce)
            cache, boot = self._answers, self.fw_boot
            for f in frames[:-1]:
                cache[f.seq] = (held, boot, nonce)
                cache.pop(f.seq - ANSWER_CACHE, None)
            self.stats.frames += len(frames) - 1
        else:
            for f, ans in zip(frames, answers, strict=True):
                self._answered(f.seq, f.time_us, ans, nonce)
        self.after_window()
        return True

    def _answered(self, seq: int, t: int, ans: ActuatorFrame, nonce: int) -> None:
        """A frame ran: its answer cached for resends, and sent unless the sim need not wait for it. A
        frame before the promised hold, with the promised outputs: the sim does not wait for it, and the
        next answer it waits for acknowledges it (cumulative). Only the answer to a frame at or past the
        hold is a new promise: the sim takes its hold from the answers it waits for, and an answer that
        breaks the promise (a reboot's outputs) is sent, but the sim does not take its hold."""
        promised = self._promised
        self._latest = ans
        self._answers[seq] = (ans, self.fw_boot, nonce)
        self._answers.pop(seq - ANSWER_CACHE, None)
        self._last_seq, self._last_time = seq, t
        self.stats.frames += 1
        if promised is None or t >= promised.hold_us:
            self._promised = ans
            self._send(self.framer.actuators(_numbered(ans, seq, t), self.fw_boot, nonce), None)
        elif (ans.duty, ans.apply_us) != (promised.duty, promised.apply_us):
            self._send(self.framer.actuators(_numbered(ans, seq, t), self.fw_boot, nonce), None)


def _numbered(ans: ActuatorFrame, seq: int, t: int) -> ActuatorFrame:
    """An answer as the answer to frame `seq` at `t` (a window's frames before its tick share one)."""
    return ans if ans.seq == seq else ans._replace(seq=seq, time_us=t)
