"""ns-3 in the loop: AODV (or OLSR) over 802.11 ad hoc on llt_jax plans, beside llt_jax's
route study of the same flows.

Two swarms of ``--uavs`` UAVs over ``--duration`` s: our smooth-turn model in 3-D (arcs,
half the segments climbing), and a 3-D random-waypoint trace written as a BonnMotion file
and read back (:func:`llt_jax.read_trace_file`). Each is flown in ns-3
(:func:`llt_jax.ns3.install_plan`: one WaypointMobilityModel per UAV, arcs within 0.1 m).
The radio: 802.11a at 6 Mbit/s, ad hoc, on a channel that is a disk of radius ``--range``
(RangePropagationLossModel on the 3-D distance), the link model llt_jax solves exactly.
``--flows`` UDP flows (source, destination) send ``--rate`` packets/s of 512 bytes from
1 s on; FlowMonitor counts what arrives and what the IP layer dropped for want of a route.
The exact link timeline (:func:`llt_jax.link_intervals`) runs in ns-3 as link-up /
link-down events (:func:`llt_jax.ns3.schedule_link_events`); the hook here counts them
and checks that ns-3's nodes are at range then (to twice the chord error).

Beside ns-3's numbers, per flow, llt_jax's exact predictions for the same (source,
destination) over the same window (:func:`llt_jax.route_study`, Hello every 1 s): the
share of time a route exists at all ("oracle"; a protocol delivering a packet needs one,
though AODV may buffer a packet until one appears), the oracle's mean hops, and how often
fewest-hop routes (what AODV looks for) and max-min LLT routes break.

    python examples/ns3_replay.py [--uavs 50] [--duration 300] [--flows 4] [--rate 2]
                                  [--routing aodv|olsr] [--scenario both|smooth|trace]
                                  [--range 500] [--neighbours 6] [--seed 0]

About 55 s for the defaults on 2 shared cores with llt_jax's compile cache warm, about 100 s
cold (ns-3's import 10-20 s of it, the trace's ns-3 run 26-32 s CPU); ns-3's
random streams follow its defaults, so a run is reproducible as a whole (one process).
Needs ns-3's Python bindings: pip install "llt_jax[ns3]".
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

import llt_jax
from llt_jax.ns3 import import_ns, install_plan, schedule_link_events
from llt_jax.scenarios import area_side

PORT = 9000
PACKET_BYTES = 512
APP_START = 1.0     # s: routes are looked for from here, in ns-3 and in the study
POLICIES = ("oracle", "hops", "llt")


def smooth_plan(n, duration, side, seed):
    """Our smooth-turn model over a side x side square at 100-300 m, half the segments
    climbing or descending at up to 3 m/s."""
    model = llt_jax.SmoothTurn(area=(0.0, 0.0, side, side), climb_prob=0.5,
                               max_climb_rate=3.0)
    return llt_jax.smooth_turn_plan(seed, n, duration, model)


def bonnmotion_trace(n, duration, side, seed, folder: Path):
    """A 3-D random-waypoint trace (legs to uniform points of the box at 10-40 m/s, pauses
    of 0-5 s) written as a BonnMotion file and read back: its ids and plan."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([0.0, 0.0, 100.0]), np.array([side, side, 300.0])
    legs = int(np.ceil(duration * 40.0 / side)) + 4     # enough legs at the top speed
    times, points = [], []
    for _ in range(n):
        p = rng.uniform(lo, hi, (legs + 1, 3))
        fly = np.linalg.norm(np.diff(p, axis=0), axis=1) / rng.uniform(10.0, 40.0, legs)
        pause = rng.uniform(0.0, 5.0, legs)
        arrive = np.cumsum(fly + pause) - pause          # arrival at leg k's end
        t = np.concatenate([[0.0], np.ravel(np.stack([arrive, arrive + pause], 1))])
        times.append(t)
        points.append(np.concatenate([p[:1], np.repeat(p[1:], 2, axis=0)]))
    plan = llt_jax.plan_from_waypoints(times, points, duration)
    path = folder / "rwp3d.movements.gz"
    llt_jax.write_trace(plan, path)
    return llt_jax.read_trace_file(path)


def simulate(ns, trace_or_plan, li, flows, args):
    """One ns-3 run: returns per flow (tx, rx, route drops) and the link events fired."""
    placed = install_plan(trace_or_plan)
    nodes = placed.nodes
    wifi = ns.WifiHelper()
    wifi.SetStandard(ns.WIFI_STANDARD_80211a)
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode", ns.StringValue("OfdmRate6Mbps"),
                                 "ControlMode", ns.StringValue("OfdmRate6Mbps"))
    channel = ns.YansWifiChannelHelper()
    channel.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel")
    channel.AddPropagationLoss("ns3::RangePropagationLossModel",
                               "MaxRange", ns.DoubleValue(args.range))
    phy = ns.YansWifiPhyHelper()
    phy.SetChannel(channel.Create())
    mac = ns.WifiMacHelper()
    mac.SetType("ns3::AdhocWifiMac")
    devices = wifi.Install(phy, mac, nodes)

    routing = ns.AodvHelper() if args.routing == "aodv" else ns.OlsrHelper()
    stack = ns.InternetStackHelper()
    stack.SetRoutingHelper(routing)
    stack.Install(nodes)
    address = ns.Ipv4AddressHelper()
    address.SetBase(ns.Ipv4Address("10.1.0.0"), ns.Ipv4Mask("255.255.0.0"))
    interfaces = address.Assign(devices)

    for f, (src, dst) in enumerate(flows.tolist()):
        server = ns.UdpServerHelper(PORT + f).Install(nodes.Get(dst))
        server.Start(ns.Seconds(0.0))
        client = ns.UdpClientHelper(interfaces.GetAddress(dst).ConvertTo(), PORT + f)
        client.SetAttribute("MaxPackets", ns.UintegerValue(2**31))
        client.SetAttribute("Interval", ns.TimeValue(ns.Seconds(1.0 / args.rate)))
        client.SetAttribute("PacketSize", ns.UintegerValue(PACKET_BYTES))
        apps = client.Install(nodes.Get(src))
        apps.Start(ns.Seconds(APP_START + 0.001 * f))
        apps.Stop(ns.Seconds(args.duration))

    fired = {"up": 0, "down": 0, "off": 0.0}
    models = [nodes.Get(k).GetObject[ns.MobilityModel]() for k in range(nodes.GetN())]

    def hook(event):            # every link change of the exact timeline, at its instant
        if not event.censored:
            fired["up" if event.up else "down"] += 1
            d = models[event.i].GetDistanceFrom(models[event.j])
            fired["off"] = max(fired["off"], abs(d - args.range))
    schedule_link_events(li, hook)

    monitor_helper = ns.FlowMonitorHelper()
    monitor = monitor_helper.InstallAll()
    ns.Simulator.Stop(ns.Seconds(args.duration + 1.0))   # 1 s for the last packets
    ns.Simulator.Run()
    monitor.CheckForLostPackets()
    classifier = ns.DynamicCast[ns.Ipv4FlowClassifier](monitor_helper.GetClassifier())
    out = np.zeros((len(flows), 3), np.int64)
    probe = ns.Ipv4FlowProbe
    for flow_id, stats in monitor.GetFlowStats():
        f = int(classifier.FindFlow(flow_id).destinationPort) - PORT
        if 0 <= f < len(flows):
            dropped = stats.packetsDropped
            route = sum(int(dropped[r]) for r in (probe.DROP_NO_ROUTE, probe.DROP_ROUTE_ERROR)
                        if r < dropped.size())
            out[f] += [int(stats.txPackets), int(stats.rxPackets), route]
    ns.Simulator.Destroy()
    return out, fired


def flow_predictions(study, n_flows, duration):
    """Per flow: oracle connected fraction and mean hops, route breaks per policy."""
    rows = []
    for f in range(n_flows):
        row = {}
        for p in POLICIES:
            m = (study.policy == p) & (study.flow == f)
            row[f"{p}_breaks"] = int(np.count_nonzero(m & ~study.censored & ~study.switched))
            if p == "oracle":
                row["connected"] = float(study.used[m].sum()) / duration
                used = study.used[m]
                row["hops"] = (float((study.hops[m] * used).sum() / used.sum())
                               if used.sum() > 0 else float("nan"))
        rows.append(row)
    return rows


def report(name, flows, counts, rows, fired, seconds, cpu):
    print(f"\n{name}: {fired['up']} link-ups and {fired['down']} link-downs fired in ns-3 "
          f"at llt_jax's instants, ns-3's distance then within {fired['off']:.3f} m of the "
          f"range; ns-3 run {seconds:.1f} s ({cpu:.1f} s CPU)")
    print(f"{'':>14} | {'ns-3':<33} | llt_jax (exact)")
    print(f"{'flow':>4} {'src':>4} {'dst':>4} | {'sent':>6} {'recv':>6} {'PDR':>6} "
          f"{'no-route':>11} | {'route exists':>12} {'hops':>5} {'b.fewest':>8} "
          f"{'b.llt':>6}")
    for f, ((src, dst), (tx, rx, drops), row) in enumerate(zip(flows.tolist(), counts, rows)):
        pdr = rx / tx if tx else float("nan")
        print(f"{f:>4} {src:>4} {dst:>4} | {tx:>6} {rx:>6} {pdr:>6.3f} {drops:>11} | "
              f"{row['connected']:>12.3f} {row['hops']:>5.2f} {row['hops_breaks']:>8} "
              f"{row['llt_breaks']:>6}")
    tx, rx = counts[:, 0].sum(), counts[:, 1].sum()
    connected = np.mean([r["connected"] for r in rows])
    print(f"all: delivered {rx}/{tx} = {rx / max(tx, 1):.3f} of packets; a route existed "
          f"{connected:.3f} of the time")
    pdr = counts[:, 1] / np.maximum(counts[:, 0], 1)
    if len(rows) > 2 and np.std(pdr) > 0:
        c = np.corrcoef(pdr, [r["connected"] for r in rows])[0, 1]
        print(f"correlation over flows of ns-3's delivery with llt_jax's route existence: "
              f"{c:.2f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--uavs", type=int, default=50)
    p.add_argument("--duration", type=float, default=300.0)
    p.add_argument("--flows", type=int, default=4)
    p.add_argument("--rate", type=float, default=2.0, help="packets/s per flow")
    p.add_argument("--routing", choices=("aodv", "olsr"), default="aodv")
    p.add_argument("--scenario", choices=("both", "smooth", "trace"), default="both")
    p.add_argument("--range", type=float, default=500.0, help="m, the radio's range")
    p.add_argument("--neighbours", type=float, default=6.0, help="mean neighbours (area)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    began, began_cpu = time.perf_counter(), time.process_time()
    side = area_side(args.uavs, args.range, args.neighbours)
    rng = np.random.default_rng(args.seed)
    flows = np.array([rng.choice(args.uavs, 2, replace=False) for _ in range(args.flows)])

    start = time.perf_counter()
    ns = import_ns()
    print(f"ns-3 imported in {time.perf_counter() - start:.1f} s; {args.uavs} UAVs, "
          f"{args.duration:g} s, range {args.range:g} m, {args.routing.upper()}, "
          f"{args.flows} flows at {args.rate:g} packets/s")
    with tempfile.TemporaryDirectory() as tmp:
        scenarios = []
        if args.scenario in ("both", "smooth"):
            scenarios.append(("smooth-turn plan (3-D arcs)",
                              smooth_plan(args.uavs, args.duration, side, args.seed)))
        if args.scenario in ("both", "trace"):
            scenarios.append(("BonnMotion trace (3-D random waypoint)",
                              bonnmotion_trace(args.uavs, args.duration, side, args.seed,
                                               Path(tmp))))
        for name, source in scenarios:
            plan = getattr(source, "plan", source)
            start = time.perf_counter()
            li = llt_jax.link_intervals(plan, args.range)
            study = llt_jax.route_study(plan, args.range, flows, policies=POLICIES,
                                        t_start=APP_START, t_end=args.duration)
            rows = flow_predictions(study, len(flows), args.duration - APP_START)
            study_s = time.perf_counter() - start
            start, cpu = time.perf_counter(), time.process_time()
            counts, fired = simulate(ns, source, li, flows, args)
            report(name, flows, counts, rows, fired, time.perf_counter() - start,
                   time.process_time() - cpu)
            print(f"(llt_jax link intervals and route study {study_s:.1f} s)")
    print(f"\ntotal {time.perf_counter() - began:.1f} s wall, "
          f"{time.process_time() - began_cpu:.1f} s CPU")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
