"""Live view of an episode in Foxglove over WebSocket (``--live``).

Episodes simulate about 50× faster than real time, so streaming the control loop as it runs
would show nothing useful. Instead :class:`LiveStreamer` plays a recording back at wall-clock
pace (``speed`` × real time) through a Foxglove WebSocket server on 127.0.0.1, with the same
channels and messages as the MCAP file: both come from :func:`puma_ismc.logs.iter_messages`.
The server advertises ``Capability.Time`` and broadcasts the simulated clock, so the Foxglove
app's timeline follows the episode. Open ``streamer.app_url`` (or connect the app to
``ws://127.0.0.1:PORT``) and load ``assets/foxglove_layout.json``.

::

    with LiveStreamer(rec, port=8765, wait_for_subscriber=30.0) as live:
        print(live.app_url)
        live.run()            # returns when the episode has been played (or stop() is called)
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import foxglove
import mujoco
import numpy as np
from foxglove.websocket import Capability, ChannelView, Client

from puma_ismc.episode import Recording, prepare_plant
from puma_ismc.logs.messages import LogMessage, iter_messages
from puma_ismc.logs.schemas import make_channels

DEFAULT_PORT = 8765
#: How often the simulated clock is broadcast, ns of simulated time.
TIME_BROADCAST_NS = 10_000_000
#: How often the static ``/scene`` is sent again, ns of simulated time, for panels that
#: subscribe after t = 0 (the app subscribes panel by panel).
SCENE_REPEAT_NS = 1_000_000_000
#: Pause after the first subscription before playing, s (lets the other panels subscribe).
SUBSCRIBE_GRACE_S = 0.5


class _SubscribeListener:
    """Server listener that notes when any client subscribes to any channel."""

    def __init__(self) -> None:
        self.subscribed = threading.Event()

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.subscribed.set()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        pass


class LiveStreamer:
    """Play a recording to a Foxglove WebSocket server at ``speed`` × real time.

    ``model`` is the plant the episode ran on (default: rebuilt from the config). ``host`` is
    127.0.0.1 unless you mean to expose the stream; ``port=0`` lets the OS pick (see
    :attr:`port`). ``wait_for_subscriber`` (s): :meth:`run` first waits up to that long for a
    client to subscribe, so the app sees the episode from its start.

    ``clock`` (s) and ``wait(seconds) -> stopped`` pace the playback: by default
    ``time.monotonic`` and a wait that :meth:`stop` interrupts; a test passes a simulated clock.
    """

    def __init__(
        self,
        rec: Recording,
        *,
        model: mujoco.MjModel | None = None,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        speed: float = 1.0,
        wait_for_subscriber: float | None = None,
        name: str = "puma_ismc",
        clock: Callable[[], float] = time.monotonic,
        wait: Callable[[float], bool] | None = None,
    ) -> None:
        if not speed > 0:
            raise ValueError(f"speed = {speed}: must be > 0")
        self.rec = rec
        self.model = model if model is not None else prepare_plant(rec.config)
        self.host = host
        self.requested_port = port
        self.speed = float(speed)
        self.wait_for_subscriber = wait_for_subscriber
        self.name = name
        self.server: Any = None
        self._ctx: foxglove.Context | None = None
        self._log: dict[str, Callable[[Any, int], None]] = {}
        self._listener = _SubscribeListener()
        self._stop = threading.Event()
        self.clock = clock
        self.wait = wait if wait is not None else self._stop.wait
        self.sent = 0  #: messages logged so far

    # -- server
    def start(self) -> LiveStreamer:
        """Start the server and advertise the episode channels (idempotent)."""
        if self.server is None:
            # keep the context referenced: channels and server detach when it is collected
            self._ctx = ctx = foxglove.Context()
            from puma_ismc.logs.protobuf import signal_field_names

            self._log = make_channels(ctx, signal_field_names(list(self.rec.signals)))
            self.server = foxglove.start_server(
                name=f"{self.name}: {self.rec.name}",
                host=self.host,
                port=self.requested_port,
                capabilities=[Capability.Time],
                server_listener=self._listener,
                context=ctx,
            )
        return self

    @property
    def port(self) -> int:
        """The port the server listens on (the OS's pick for ``port=0``)."""
        self._require_server()
        return int(self.server.port)

    @property
    def ws_url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def app_url(self) -> str:
        """Link that opens the Foxglove app connected to this server."""
        self._require_server()
        return str(self.server.app_url())

    def _require_server(self) -> None:
        if self.server is None:
            raise RuntimeError("the live server is not running; call start() first")

    # -- streaming
    def run(self) -> int:
        """Play the episode, paced at ``speed`` × real time; returns the messages sent.

        Returns early when :meth:`stop` is called (from another thread or a signal handler).
        """
        self.start()
        if self.wait_for_subscriber:
            self._wait_subscriber(self.wait_for_subscriber)
        return self.play(iter_messages(self.rec, self.model))

    def _wait_subscriber(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while not self._listener.subscribed.is_set() and not self._stop.is_set():
            if time.monotonic() >= deadline:
                break
            self._listener.subscribed.wait(0.05)
        if self._listener.subscribed.is_set():
            self._stop.wait(SUBSCRIBE_GRACE_S)

    def play(self, messages: Any) -> int:
        """Send ``(topic, payload, log_time_ns)`` messages paced by their log times.

        Broadcasts the simulated clock every :data:`TIME_BROADCAST_NS` and repeats the last
        ``/scene`` every :data:`SCENE_REPEAT_NS`, so late subscribers still get the geometry.
        """
        self._require_server()
        log, server, stop, clock, wait = self._log, self.server, self._stop, self.clock, self.wait
        start = clock()
        t_first: int | None = None
        next_clock = next_scene = None
        scene: Any = None
        m: LogMessage
        for m in messages:
            if stop.is_set():
                break
            topic, payload, t_ns = m
            if t_first is None:
                t_first = t_ns
            delay = start + (t_ns - t_first) / 1e9 / self.speed - clock()
            if delay > 0 and wait(delay):
                break
            if next_clock is None or t_ns >= next_clock:
                server.broadcast_time(t_ns)
                next_clock = t_ns + TIME_BROADCAST_NS
            if topic == "/scene":
                scene, next_scene = payload, t_ns + SCENE_REPEAT_NS
            elif scene is not None and next_scene is not None and t_ns >= next_scene:
                log["/scene"](scene, t_ns)
                next_scene = t_ns + SCENE_REPEAT_NS
            log[topic](payload, t_ns)
            self.sent += 1
        return self.sent

    def stop(self) -> None:
        """Stop streaming and shut the server down (safe to call twice)."""
        self._stop.set()
        server, self.server = self.server, None
        if server is not None:
            server.stop()
        self._ctx = None

    def __enter__(self) -> LiveStreamer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def stream_live(
    rec: Recording,
    *,
    model: mujoco.MjModel | None = None,
    port: int = DEFAULT_PORT,
    speed: float = 1.0,
    wait_for_subscriber: float | None = 60.0,
    hold: bool = True,
) -> int:
    """Serve ``rec`` live to Foxglove (blocking): print the app link, wait up to
    ``wait_for_subscriber`` s for the app, play the episode, then (``hold``) keep the server up
    until Ctrl-C so the app keeps its connection. Returns the messages sent."""
    with LiveStreamer(
        rec, model=model, port=port, speed=speed, wait_for_subscriber=wait_for_subscriber
    ) as live:
        print(f"Foxglove live stream of {rec.name!r} on {live.ws_url}", flush=True)
        print(f"  open {live.app_url}", flush=True)
        try:
            sent = live.run()
            print(f"episode played ({sent} messages)", flush=True)
            if hold:
                print("Ctrl-C to stop the server", flush=True)
                while True:
                    time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return live.sent


#: Upper bound of the live stream's rate (control steps sent per second of simulated time).
LIVE_RATE_HZ = 100.0


class LiveStep:
    """``on_step`` callback of :func:`~puma_ismc.episode.run_episode` that streams the episode
    while it is simulated: every ``ceil(1 / (rate · dt))``-th step (≤ :data:`LIVE_RATE_HZ`) it
    sends ``/control``, ``/joint_states`` and ``/tf`` of that step, built from the stepper's
    recorded row (true state, applied τ) and the plan, and waits until the wall clock has run
    ``t / speed`` since the first step. ``run_episode`` calls :meth:`bind` with the stepper
    before the loop. The messages are those of the file (:mod:`puma_ismc.logs.messages`)."""

    def __init__(self, streamer: LiveStreamer, speed: float = 1.0, rate: float = LIVE_RATE_HZ):
        self.live, self.speed, self.rate = streamer, float(speed), rate
        self.sent = 0
        self._start: float | None = None

    def bind(self, *, stepper, controller, plan, model, config) -> None:
        from puma_ismc.logs.messages import TreeTf, _tf_every, robot_description
        from puma_ismc.logs.schemas import timestamp  # noqa: F401

        self.stepper, self.controller, self.plan, self.m, self.cfg = (
            stepper, controller, plan, model, config,
        )  # fmt: skip
        self.every = _tf_every(config.physics.control_period, self.rate)
        self.tree = TreeTf(model)
        self.live.start()
        self.live._log["/robot_description"](robot_description(model), 0)

    def _row(self, k: int):
        from puma_ismc.episode.recording import finish

        sl = slice(k, k + 1)
        one = self.plan.steps(sl)
        get = getattr(self.controller, "signals", None)
        sig = {k2: np.asarray(v, float)[None] for k2, v in (get() if get else {}).items()}
        return finish(self.cfg, one, self.m, self.stepper.state[0, sl], self.stepper.tau[0, sl],
                      sig)  # fmt: skip

    def __call__(self, k: int) -> None:
        if k % self.every:
            return
        from puma_ismc.logs.messages import control_payloads, signal_fields

        rec = self._row(k)
        t_ns = round(float(rec.arrays["t"][0]) * 1e9)
        live = self.live
        now = live.clock()
        if self._start is None:
            self._start = now - t_ns / 1e9 / self.speed
        delay = self._start + t_ns / 1e9 / self.speed - now
        if delay > 0 and live.wait(delay):
            return
        live.server.broadcast_time(t_ns)
        pos, quat = self.tree.poses(rec.arrays, [0], int(rec.meta["state_spec"]))
        live._log["/control"](control_payloads(rec.arrays, signal_fields(rec))[0], t_ns)
        live._log["/joint_states"](self.tree.joint_states([t_ns], rec.arrays, [0])[0], t_ns)
        live._log["/tf"](self.tree.tf([t_ns], pos, quat)[0], t_ns)
        self.sent += 3


def stream_episode_live(
    cfg,
    model: mujoco.MjModel | None = None,
    *,
    speed: float = 1.0,
    port: int = DEFAULT_PORT,
    wait_for_subscriber: float | None = None,
    streamer: LiveStreamer | None = None,
):
    """Run the episode of ``cfg`` while streaming it live (``--live``), paced at ``speed`` ×
    real time and decimated to ≤ 100 Hz; returns the :class:`~puma_ismc.episode.Recording`
    (the same as ``run_episode(cfg, model)``'s: streaming only reads the loop's state)."""
    from puma_ismc.episode import run_episode

    signals = _signal_names(cfg)
    live = streamer or LiveStreamer(_Placeholder(cfg, signals), model=model, port=port,
                                    speed=speed)  # fmt: skip
    with live:
        if wait_for_subscriber:
            live._wait_subscriber(wait_for_subscriber)
        print(f"Foxglove live stream on {live.ws_url}: open {live.app_url}", flush=True)
        return run_episode(cfg, model, on_step=LiveStep(live, speed))


def _signal_names(cfg) -> list[str]:
    """The protobuf field names of the signals of ``cfg``'s controller (one dry call)."""
    from puma_ismc.episode import plan_episode
    from puma_ismc.episode.runner import make_controller
    from puma_ismc.logs.protobuf import signal_field_names

    c = make_controller(cfg, plan_episode(cfg))
    get = getattr(c, "signals", None)
    if get is None:
        return []
    c.reset((3,))
    z = np.zeros(3)
    c(0.0, z, z, z, z, z)
    return signal_field_names(list(get()))


class _Placeholder:
    """What :class:`LiveStreamer` needs of a recording before the episode exists."""

    def __init__(self, cfg, signal_fields: list[str]):
        self.config, self.name, self.signals = cfg, cfg.name, dict.fromkeys(signal_fields)
