"""The bench groups: each runs its measurements and adds its figures, details and notes.

`latency`, `loop`, `sim`, `telemetry` share one signature (`context` carries a figure one group
hands to a later one in the same run); `soak` takes its length in minutes instead.
"""

from __future__ import annotations

from typing import Any

from lab.bench.figures import Figures, ge, le, zero
from lab.bench.schema import Target

MB = 1024 * 1024
HELD_LAG_MS = 250.0
"""Telemetry keeps up with a rate when nothing is dropped or lost and the IMU lag's p99 stays
under this: a quarter of a second behind is where a live view stops feeling live."""


def group_latency(quick: bool, figs: Figures, details: dict[str, Any], notes: list[str],
                  context: dict[str, Any]) -> None:
    from lab.bench.latency import measure_topology, path_costs_us
    from lab.bench.processes import TOPOLOGIES

    samples = 16 if quick else 300
    for topology in TOPOLOGIES:
        figs.mark_load()
        r = measure_topology(topology, samples)
        details[topology] = r
        t = topology
        where = "peers as `blimp sim`" if t == "peers" else "via a router as docker compose"
        figs.add(f"{t}.ratio_p50", f"ours / raw echo, p50 ({where})", r["ratio_p50"], "x",
                 le(2.0, "issue 14"), ratio=True)
        figs.add(f"{t}.ratio_p99", f"ours / raw echo, p99 ({t})", r["ratio_p99"], "x", ratio=True)
        # Each timed distribution of the run: its figure key, what it times, which statistics
        # are shown; the one with a target is the pilot event's p99.
        for name, key, what, stats in (
                ("ours", "ours", "pilot event -> motor command", ("p50", "p99", "max")),
                ("controller_inner", "inner", "of which in the controller: arrival -> motor put",
                 ("p50", "p99")),
                ("raw_echo", "raw_echo", "raw zenoh echo", ("p50", "p99", "max")),
                ("raw_mailbox_echo", "raw_mailbox_echo",
                 "raw zenoh echo through the bus's mailbox hand-off", ("p50", "p99")),
                ("raw_one_way", "raw_one_way", "raw zenoh one way", ("p50", "p99"))):
            for stat in stats:
                target = (le(20.0, "a tenth of the 200 ms reaction window")
                          if (name, stat) == ("ours", "p99") else None)
                figs.add(f"{t}.{key}_{stat}_ms", f"{what}, {stat} ({t})", r[name][f"{stat}_ms"],
                         "ms", target)
        figs.add(f"{t}.events_lost", f"events not acted on at once (no event step in 200 ms, {t})",
                 int(r["lost"]["ours"]), "", zero())
        figs.add(f"{t}.samples", f"pilot events timed ({t})", int(r["ours"]["n"]), "")
    context["peers_hop_ms"] = details["peers"]["raw_mailbox_echo"]["p50_ms"] / 2.0
    costs = path_costs_us(500 if quick else 3000)
    details["path_costs_us"] = costs
    before_put_us = costs["decode_pilot_us"] + costs["control_step_us"] + costs["encode_motor_us"]
    figs.add("python_work_us", "decode pilot + step + build/encode motor command, in process "
             "(median)", before_put_us, "us")
    for t in TOPOLOGIES:
        r = details[t]
        added_ms = r["ours"]["p50_ms"] - r["raw_echo"]["p50_ms"]
        if added_ms <= 0:
            continue
        handoff_ms = r["raw_mailbox_echo"]["p50_ms"] - r["raw_echo"]["p50_ms"]
        inner_ms = r["controller_inner"]["p50_ms"]
        figs.add(f"{t}.added_ms", f"added over raw echo, p50 ({t})", added_ms, "ms")
        figs.add(f"{t}.share_handoff", f"share of it: mailbox hand-off ({t})",
                 handoff_ms / added_ms, "x", ratio=True)
        figs.add(f"{t}.share_inner", f"share of it: controller arrival -> motor put ({t})",
                 inner_ms / added_ms, "x", ratio=True)
        figs.add(f"{t}.share_python", f"share of it: Python work before the put ({t})",
                 before_put_us / 1e3 / added_ms, "x", ratio=True)
    notes.append(
        f"payload {details['peers']['payload_bytes']} bytes both ways for the raw echo; the "
        "controller runs MANUAL; a stick event (-0.5 <-> +0.5 from rest) every 0.25 s, raw and "
        "mailbox pings taking turns every 25 ms between them, in the same processes; the caused "
        "command is the event step's (it re-uses the previous IMU stamp). Shares are of "
        "medians, so they need not sum to 1; what is left is thread wake-ups and the GIL in the "
        "controller process (its IMU path runs alongside).")


def group_loop(quick: bool, figs: Figures, details: dict[str, Any], notes: list[str],
               context: dict[str, Any]) -> None:
    from lab.bench.controller_step import run_controller_bench
    from lab.bench.latency import summary_ms
    from lab.bench.session import deviation_stats_ms, run_session

    step = run_controller_bench(n_steps=1000 if quick else 5000)
    details["controller_step_us"] = step
    for mode in ("assist", "manual", "continuous"):
        figs.add(f"step_{mode}_p50_us", f"controller step in process, {mode}, p50",
                 step[f"{mode}_median_us"], "us", le(50.0, "<1 % of a 200 Hz period"))
        figs.add(f"step_{mode}_p99_us", f"controller step in process, {mode}, p99",
                 step[f"{mode}_p99_us"], "us")
    seconds = 4.0 if quick else 30.0
    for rate in (100, 200):
        figs.mark_load()
        rec = run_session(seconds, imu_rate_hz=rate, telemetry=True)
        period = 1.0 / rate
        imu = deviation_stats_ms(rec.imu_arrivals_ns, period)
        motor = deviation_stats_ms(rec.motor_arrivals_ns, period)
        cpu = _cpu_shares(rec)
        inner = summary_ms([round(x * 1e9) for x in rec.step_latencies_s])
        figs.add(f"controller_inner_{rate}hz_p50_us",
                 f"controller: input arrival -> motor command put, p50 ({rate} Hz)",
                 1e3 * inner["p50_ms"], "us")
        figs.add(f"controller_inner_{rate}hz_p99_us",
                 f"controller: input arrival -> motor command put, p99 ({rate} Hz)",
                 1e3 * inner["p99_ms"], "us")
        details[f"session_{rate}hz"] = {"imu_deviation": imu, "motor_deviation": motor,
                                        "cpu_share_of_one_core": cpu, "wall_s": rec.wall_s,
                                        "per_topic": dict(rec.per_topic),
                                        "sim_exit": rec.returncode}
        half = le(500.0 * period, "half a period")
        figs.add(f"imu_{rate}hz_dev_p50_ms", f"IMU period deviation at {rate} Hz, p50",
                 imu["p50_ms"], "ms")
        figs.add(f"imu_{rate}hz_dev_p99_ms", f"IMU period deviation at {rate} Hz, p99",
                 imu["p99_ms"], "ms", half)
        figs.add(f"control_{rate}hz_dev_p50_ms",
                 f"control loop (motor command) period deviation at {rate} Hz, p50",
                 motor["p50_ms"], "ms")
        figs.add(f"control_{rate}hz_dev_p99_ms",
                 f"control loop (motor command) period deviation at {rate} Hz, p99",
                 motor["p99_ms"], "ms", half)
        for name, share in cpu.items():
            figs.add(f"cpu_{rate}hz_{name}", f"CPU of {name} at {rate} Hz IMU, % of one core",
                     100.0 * share, "%")
    notes.append("period deviations are |interval - period| between arrivals seen by the "
                 "bench's own Zenoh session (its delivery jitter is included); event steps "
                 "re-use the IMU stamp and are left out; CPU from /proc over the session.")


def _cpu_shares(rec: Any, field: str = "cpu_s") -> dict[str, float]:
    """Seconds of `field` (CPU, or runqueue wait) per wall second of each service, between the
    first and the last /proc reading that saw all of them once the flight was on (start-up
    imports left out)."""
    flying = [(t, s) for t, s in rec.proc_samples
              if rec.first_imu_t_s is not None and t >= rec.first_imu_t_s + 0.5]
    if not flying:
        return {}
    most = max(len(x) for _, x in flying)
    full = [(t, s) for t, s in flying if len(s) == most]
    if len(full) < 2:
        return {}
    (t0, s0), (t1, s1) = full[0], full[-1]
    return {n: (getattr(s1[n], field) - getattr(s0[n], field)) / (t1 - t0) for n in s0 if n in s1}


def group_sim(quick: bool, figs: Figures, details: dict[str, Any], notes: list[str],
              context: dict[str, Any]) -> None:
    from lab.bench.physics import run_physics_bench
    from lab.bench.session import run_session

    phys = (run_physics_bench(single_steps=1000, batch_steps=50, repeats=2) if quick
            else run_physics_bench())
    details["physics"] = phys
    figs.add("one_blimp_rtf", "physics, one blimp in process (RK4 at 200 Hz), real-time factor",
             phys["single_realtime_factor"], "x", ge(200.0, "README promise, quiet machine"),
             ratio=True)
    figs.add("one_blimp_step_us", "physics, one blimp, per step", phys["single_step_us"], "us")
    figs.add("batch256_rtf", "physics, batch of 256, aggregate real-time factor",
             phys["batch_realtime_factor_aggregate"], "x", ge(5000.0, "README promise"),
             ratio=True)
    figs.add("batch256_per_vehicle_us", "physics, batch of 256, per vehicle-step",
             phys["batch_step_per_vehicle_us"], "us")
    sim_s = 5.0 if quick else 60.0
    figs.mark_load()
    rec = run_session(sim_s, telemetry=False, lockstep=True, sample_every_s=0.2)
    arrivals = rec.imu_arrivals_ns
    samples = len(arrivals)
    steady_wall = (arrivals[-1] - arrivals[0]) / 1e9 if samples > 1 else float("nan")
    imu_period = 0.01  # the driver's default IMU rate, 100 Hz
    steady_sim = (samples - 1) * imu_period
    cpu = _cpu_shares(rec)
    runq = _cpu_shares(rec, "runqueue_wait_s")
    details["lockstep"] = {"runqueue_wait_per_wall": runq, "sim_s": sim_s, "wall_s": rec.wall_s,
                           "imu_samples": samples,
                           "cpu_share_of_one_core": cpu,
                           "sim_exit": rec.returncode}
    figs.add("lockstep_rtf", "`blimp sim --lockstep`, 3 processes over Zenoh, real-time factor "
             "(steady)", steady_sim / steady_wall, "x", ge(1.0, "faster than real time"),
             ratio=True)
    figs.add("lockstep_rtf_with_startup", "the same, start-up included", sim_s / rec.wall_s, "x",
             ratio=True)
    figs.add("lockstep_cycle_mean_ms", "lockstep wall time per IMU sample, mean",
             1e3 * steady_wall / max(samples - 1, 1), "ms")
    busy = sum(cpu.values())
    cycle_ms = 1e3 * steady_wall / max(samples - 1, 1)
    figs.add("lockstep_cpu_per_wall", "lockstep: CPU seconds of its processes per wall second",
             busy, "x", ratio=True)
    if "peers_hop_ms" not in context:  # `blimp bench sim` alone: measure the hop here
        from lab.bench.latency import measure_topology

        r = measure_topology("peers", 60)
        context["peers_hop_ms"] = r["raw_mailbox_echo"]["p50_ms"] / 2.0
    hop_ms = context["peers_hop_ms"]
    # Serial chain per sample: driver -> pilot (truth), pilot -> controller (command),
    # controller -> driver (motors); the IMU to the controller travels beside the truth.
    expected_ms = 3 * hop_ms + busy * cycle_ms
    runq_ms = sum(runq.values()) * cycle_ms
    figs.add("lockstep_hop_ms", "one hop: raw zenoh one way + the bus's hand-off (from the "
             "mailbox echo, p50)", hop_ms, "ms")
    figs.add("lockstep_cpu_ms_per_cycle", "CPU of all lockstep processes per IMU sample",
             busy * cycle_ms, "ms")
    figs.add("lockstep_runq_ms_per_cycle", "their threads' wait for a core per IMU sample "
             "(/proc schedstat)", runq_ms, "ms")
    figs.add("lockstep_cycle_over_work", "cycle / (3 hops + CPU per sample)",
             cycle_ms / expected_ms, "x", le(1.5, "no hidden waits on a quiet machine"),
             ratio=True)
    figs.add("lockstep_cycle_over_work_and_load", "cycle / (3 hops + CPU + wait for a core)",
             cycle_ms / (expected_ms + runq_ms), "x", le(1.5, "no hidden waits"), ratio=True)
    if cycle_ms <= 1.5 * expected_ms:
        bound = ("physics, Python work and transport: a cycle costs what its three hops and "
                 "its CPU work add up to")
    elif cycle_ms <= 1.5 * (expected_ms + runq_ms):
        bound = ("physics, Python work and transport, stretched by waiting for a core (other "
                 "load): hops + CPU + run-queue wait account for a cycle")
    else:
        bound = ("waits that are neither transport, work nor run-queue (sleeps or polling): a "
                 "cycle costs more than all of those add up to")
    details["lockstep"]["bounded_by"] = bound
    notes.append(f"lockstep is bounded by {bound}. In the code every wait in the chain is a "
                 "condition variable or mailbox woken by the message itself (no sleeps, no "
                 "polling).")


def group_telemetry(quick: bool, figs: Figures, details: dict[str, Any],
                    notes: list[str], context: dict[str, Any]) -> None:
    from lab.bench.telemetry import run_telemetry_bench

    seconds = 1.0 if quick else 10.0
    for n in (1, 2, 8):
        figs.mark_load()
        r = run_telemetry_bench(seconds, [f"blimp{i + 1}" for i in range(n)], transport="zenoh")
        details[f"vehicles_{n}"] = r
        lag_p99 = r["imu_lag_p99_ms"]
        kept_up = (r["dropped_msgs"] == 0 and r["lost_in_transport"] == 0
                   and lag_p99 == lag_p99 and lag_p99 <= HELD_LAG_MS)
        figs.add(f"v{n}_offered_msg_s", f"{n} vehicle(s): offered over Zenoh", r["offered_rate_hz"],
                 "msg/s")
        figs.add(f"v{n}_held_msg_s", f"{n} vehicle(s): rate held (0 drops, 0 lost, lag p99 "
                 f"<= {HELD_LAG_MS:.0f} ms)", r["offered_rate_hz"] if kept_up else 0.0, "msg/s")
        figs.add(f"v{n}_logged_msg_s", f"{n} vehicle(s): logged per wall second (with drain)",
                 r["throughput_msgs_s"], "msg/s")
        figs.add(f"v{n}_drain_s", f"{n} vehicle(s): backlog drain after the last put",
                 r["drain_after_publish_s"], "s")
        figs.add(f"v{n}_dropped", f"{n} vehicle(s): dropped", int(r["dropped_msgs"]), "", zero())
        figs.add(f"v{n}_lost_in_transport", f"{n} vehicle(s): lost in transport",
                 int(r["lost_in_transport"]), "", zero())
        figs.add(f"v{n}_cpu", f"{n} vehicle(s): telemetry CPU, % of one core",
                 100.0 * r["cpu_share_of_one_core"], "%")
        figs.add(f"v{n}_sender_late_p99_ms", f"{n} vehicle(s): sender's lateness behind "
                 "schedule, p99 (in the lag)", r.get("sender", {}).get("late_p99_ms"), "ms")
        figs.add(f"v{n}_imu_lag_p50_ms", f"{n} vehicle(s): IMU put -> logged to Rerun, p50",
                 r["imu_lag_p50_ms"], "ms")
        figs.add(f"v{n}_imu_lag_p99_ms", f"{n} vehicle(s): IMU put -> logged to Rerun, p99",
                 r["imu_lag_p99_ms"], "ms")
    notes.append("per vehicle: 200 Hz IMU + truth, 200 Hz status + motors, 50 Hz pilot, "
                 "4 heartbeats, published by a separate process; lag runs from a sample's "
                 "scheduled put and ends when the Rerun log call returns (the SDK flushes to "
                 "the viewer at most flush_interval_s later; the viewer's rendering is not "
                 "measured).")


def group_mavlink(quick: bool, figs: Figures, details: dict[str, Any], notes: list[str],
                  context: dict[str, Any]) -> None:
    from lab.bench.mavlink_latency import measure

    figs.mark_load()
    r = measure(16 if quick else 200)
    details.update(r)
    figs.add("to_pilot_p50_ms", "MANUAL_CONTROL -> PilotCommand on the bus, p50 (the bridge's "
             "share)", r["to_pilot"]["p50_ms"], "ms", le(3.0, "issue 23"))
    figs.add("to_pilot_p99_ms", "MANUAL_CONTROL -> PilotCommand, p99", r["to_pilot"]["p99_ms"],
             "ms")
    figs.add("to_motor_p50_ms", "MANUAL_CONTROL -> motor command, p50", r["to_motor"]["p50_ms"],
             "ms")
    figs.add("to_motor_p99_ms", "MANUAL_CONTROL -> motor command, p99", r["to_motor"]["p99_ms"],
             "ms")
    figs.add("events_lost", "stick steps with no PilotCommand or motor change in 200 ms",
             int(r["lost"]), "", zero())
    figs.add("samples", "stick steps timed", int(r["to_pilot"]["n"]), "")
    notes.append(
        "pymavlink in the bench process is the ground station (HEARTBEAT 1 Hz, MANUAL_CONTROL "
        "x -500 <-> 500 every 0.25 s, repeated at ~50 Hz in between); driver (sim), controller "
        "(MANUAL) and `blimp mavlink` are separate processes in the peers topology. The bridge's "
        "share includes the UDP hop in and one Zenoh hop out to the bench.")


def group_soak(quick: bool, figs: Figures, details: dict[str, Any], notes: list[str],
               minutes: float) -> None:
    from lab.bench.session import run_session

    seconds = 60.0 * minutes
    warmup = min(30.0, 0.2 * seconds)
    rec = run_session(seconds, telemetry=True, sample_every_s=5.0 if seconds > 120 else 1.0)
    series = rec.proc_samples
    start = next((s for t, s in series if t >= warmup and len(s) == 4), None)
    end_candidates = [s for _, s in series if len(s) == 4]
    end = end_candidates[-1] if end_candidates else None
    rss = {n: [(round(t, 1), s[n].rss_bytes) for t, s in series if n in s]
           for n in ("driver", "controller", "pilot", "telemetry")}
    details.update(minutes=minutes, warmup_s=warmup, wall_s=rec.wall_s, sim_exit=rec.returncode,
                   per_topic=dict(rec.per_topic), heartbeat_counters=rec.heartbeats,
                   rss_series_bytes={n: v[:: max(1, len(v) // 40)] for n, v in rss.items()})
    figs.add("minutes", "real-time session length", minutes, "min")
    if start is None or end is None:
        raise RuntimeError("soak: never saw all four services running after the warm-up")
    for name in ("driver", "controller", "pilot", "telemetry"):
        figs.add(f"{name}_rss_start_mb", f"{name} RSS after {warmup:.0f} s warm-up",
                 start[name].rss_bytes / MB, "MB")
        figs.add(f"{name}_rss_end_mb", f"{name} RSS at the end", end[name].rss_bytes / MB, "MB")
        figs.add(f"{name}_rss_growth_mb", f"{name} RSS growth", (end[name].rss_bytes
                 - start[name].rss_bytes) / MB, "MB", Target(op="<", value=5.0, why="issue 10"))
    for topic, count in sorted(rec.per_topic.items()):
        figs.add(f"msgs.{topic}", f"messages seen on {topic}", int(count), "")
    rejected = sum(v for c in rec.heartbeats.values() for k, v in c.items()
                   if k.endswith(".rejected"))
    dropped = sum(v for c in rec.heartbeats.values() for k, v in c.items()
                  if "drop" in k and not k.startswith("max"))
    figs.add("rejected", "payloads rejected by any service", int(rejected), "", zero())
    figs.add("dropped", "messages dropped by any service", int(dropped), "", zero())
    notes.append("RSS from /proc/PID/statm; start is after the warm-up (imports, first "
                 "allocations), end is the last reading with all four services up; counters "
                 "from each service's last heartbeat; the pilot flies a repeating 20 s pattern.")

