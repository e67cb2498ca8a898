"""The framed serial protocol (docs/protocol.md): Python and the C firmware/link agree byte for
byte, the C target side handles loss, duplicates and corruption, refuses bad parameter updates,
restores its compiled block on RESET, and its frame parser survives 100,000 random byte streams
under AddressSanitizer and UndefinedBehaviorSanitizer; 10^7 corrupted frames: none acted on."""

from __future__ import annotations

import math
import re
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from rfpt.controllers._rfpt_config import (
    P_A_C,
    P_B_C,
    P_DT,
    P_JOINTS,
    P_K_C,
    P_ORDER,
    PJ_GAINS,
    PJ_MODEL,
)
from rfpt.experiments import load_scenario
from rfpt.export import export_scenario
from rfpt.pil import _protocol as proto
from rfpt.pil import build_fuzzer, build_host_link
from rfpt.pil._device import DeviceSimulator, HostLinkLibrary

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")

FUZZ_STREAMS = 100_000
CORRUPTED_FRAMES = 10_000_000
"""Frames with 2-8 substituted bytes through the frame check (docs/protocol.md §1)."""
FW = Path(__file__).resolve().parents[1] / "firmware"
G0, G1, G2 = (P_JOINTS + PJ_GAINS + i for i in range(3))
"""Packed indices of joint 0's gains (order 3: G2 the last)."""
MODEL0 = P_JOINTS + PJ_MODEL
"""Packed index of joint 0's first model parameter."""


@pytest.fixture(scope="module")
def header(tmp_path_factory):
    out = tmp_path_factory.mktemp("pil-link")
    return export_scenario(load_scenario("vdp_double_compartment_noisy"), out)["header"]


@pytest.fixture(scope="module")
def clib(header, tmp_path_factory) -> HostLinkLibrary:
    return HostLinkLibrary(build_host_link(header, "double", tmp_path_factory.mktemp("b")))


def _device(clib: HostLinkLibrary) -> DeviceSimulator:
    return DeviceSimulator(clib.lib._name, fd=-1)


def test_crc32_is_zlibs_in_both_implementations(clib):
    assert proto.crc32(b"123456789") == 0xCBF43926  # the catalogued check value
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 3, 4, 7, 100, 419, 481, 485):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert clib.crc32(data) == proto.crc32(data) == zlib.crc32(data)
    # the C table is the one generated from the polynomial (one definition)
    text = (FW / "link" / "rfpt_link.c").read_text()
    assert f"crc32_table[256] = {proto.crc32_c_table()};" in text
    assert len(proto.crc32_table()) == 256 and proto.crc32_table()[1] == 0x77073096


@pytest.mark.parametrize("n", [0, 1, 2, 253, 254, 255, 256, 508, 509, 700])
def test_cobs_round_trip_and_agreement(clib, n):
    rng = np.random.default_rng(n)
    data = rng.integers(0, 256, n, dtype=np.uint8)
    data[rng.random(n) < 0.1] = 0
    raw = data.tobytes()
    enc = proto.cobs_encode(raw)
    assert b"\x00" not in enc
    assert clib.cobs_encode(raw) == enc
    assert proto.cobs_decode(enc) == raw
    assert clib.cobs_decode(enc) == raw
    assert len(enc) <= n + n // 254 + 1


def test_cobs_rejects_what_is_not_cobs(clib):
    for bad in (b"\x05\x01", b"\x03\x00\x01", b"\x00"):
        with pytest.raises(proto.ProtocolError):
            proto.cobs_decode(bad)
        assert clib.cobs_decode(bad) is None


def _cycle(seq=7, n=2, params=(), derivatives=False) -> proto.Cycle:
    joints = tuple(proto.JointSample(q=0.1 * j - 1e-17, q_nominal=math.pi * j,
                                     dq_nominal=-2.5 + j, ddq_nominal=1e300 * (j + 1),
                                     dq=float("nan") if j else 3.0, ddq=-0.0)
                   for j in range(n))
    return proto.Cycle(seq, 1.234, 1e-3, joints, params, derivatives)


@pytest.mark.parametrize("params", [(), ((P_K_C, 2.5e5),),
                                    ((G0, 4096.0), (G1, 768.0), (G2, 48.0)), ((300, 1.0),)])
@pytest.mark.parametrize("derivatives", [False, True])
def test_python_encodes_c_decodes_the_cycle(clib, params, derivatives):
    c = _cycle(params=params, derivatives=derivatives)
    payload = c.encode()
    wire = proto.frame(payload)
    assert clib.frame(payload) == wire  # the same bytes on the wire
    body = clib.unframe(wire[:-1])
    assert body == payload
    err, flat = clib.decode_cycle(body)
    assert err == 0
    assert flat[0] == 7 and flat[1] == 2 and flat[3] == 1.234 and flat[4] == 1e-3
    for j, s in enumerate(c.joints):  # q, dq, ddq, q_nom, dq_nom, ddq_nom, bit for bit
        got = flat[5 + 6 * j:11 + 6 * j]
        want = [s.q, s.dq if derivatives else 0.0, s.ddq if derivatives else 0.0,
                s.q_nominal, s.dq_nominal, s.ddq_nominal]
        assert np.array_equal(got, want, equal_nan=True)
        assert [struct.pack("<d", x) for x in got] == [struct.pack("<d", x) for x in want]
    assert flat[17] == len(params)  # after 2 joints of 6: the updates
    for i, update in enumerate(params):
        assert tuple(flat[18 + 2 * i:20 + 2 * i]) == update
    # and the C encoder writes the same payload back
    assert clib.encode_cycle(flat) == payload
    assert proto.decode(clib.encode_cycle(flat)).encode() == payload


def test_c_encodes_python_decodes_the_reply(clib):
    r = proto.Reply(seq=0xFFFFFFFE, flags=proto.FLAG_GAP, crc_errors=65535, cycles=123456,
                    u=(1.5e-300, -7.25, float("inf")), fault=(0, 3, 1))
    payload = clib.encode_reply(r)
    assert payload == proto.encode_reply(r)
    back = proto.decode(proto.unframe(clib.frame(payload)[:-1]))
    assert back == r
    err, flat = clib.decode_reply(proto.encode_reply(r))
    assert err == 0 and flat[0] == r.seq and flat[3] == 65535 and flat[4] == 123456
    assert list(flat[5:11]) == [1.5e-300, 0, -7.25, 3, math.inf, 1]


def test_one_flipped_bit_is_always_rejected(clib):
    wire = proto.frame(_cycle().encode())
    for i in range(len(wire) - 1):
        for b in range(8):
            bad = bytearray(wire[:-1])
            bad[i] ^= 1 << b
            if 0 in bad:
                continue  # a split frame: two bad frames, both rejected below too
            assert clib.unframe(bytes(bad)) is None
            with pytest.raises(proto.ProtocolError):
                proto.unframe(bytes(bad))


def _replies(data: bytes) -> list:
    reader = proto.FrameReader()
    return [proto.decode(p) for p in reader.feed(data)]


def test_target_side_acts_once_and_bridges_lost_frames(clib):
    dev = _device(clib)
    (info,) = _replies(dev.feed(proto.frame(proto.hello())))
    assert isinstance(info, proto.Info) and info.dt == 1e-3 and info.real_size == 8

    def cycle(seq, q=0.01):
        c = proto.Cycle(seq, seq * 1e-3, 1e-3, (proto.JointSample(q, 0.0, 15.0, 0.0),))
        return proto.frame(c.encode())

    (r0,) = _replies(dev.feed(cycle(0)))
    assert r0.seq == 0 and r0.flags == 0 and math.isfinite(r0.u[0])
    # a duplicate is answered again, flagged, and not run a second time
    (again,) = _replies(dev.feed(cycle(0)))
    assert again.flags & proto.FLAG_DUPLICATE and again.u == r0.u
    assert dev.counters()["frames"] == 1
    # a corrupted frame is never acted on: counted and answered with an ERROR
    bad = bytearray(cycle(1))
    bad[10] ^= 0x10
    (err,) = _replies(dev.feed(bytes(bad)))
    assert isinstance(err, proto.Error) and err.code == proto.ERR_CRC and err.crc_errors == 1
    assert dev.counters() == {"crc_errors": 1, "frames": 1, "bridged": 0}
    # frames 1 and 2 lost: the target bridges them with NaN samples before cycle 3
    (r3,) = _replies(dev.feed(cycle(3)))
    assert r3.flags & proto.FLAG_GAP and r3.crc_errors == 1
    assert dev.counters()["bridged"] == 2
    # a stale frame is refused
    (stale,) = _replies(dev.feed(cycle(2)))
    assert isinstance(stale, proto.Error) and stale.code == proto.ERR_STALE
    # another dt, another joint count, another version: refused, not acted on
    wrong_dt = proto.Cycle(4, 0.0, 2e-3, (proto.JointSample(0.0, 0.0, 0.0, 0.0),))
    (e_dt,) = _replies(dev.feed(proto.frame(wrong_dt.encode())))
    assert e_dt.code == proto.ERR_DT
    (e_n,) = _replies(dev.feed(proto.frame(_cycle(seq=4, n=2).encode())))
    assert e_n.code == proto.ERR_JOINTS
    v2 = bytearray(_cycle(seq=4, n=1).encode())
    v2[0] = proto.VERSION + 7
    (e_v,) = _replies(dev.feed(proto.frame(bytes(v2))))
    assert e_v.code == proto.ERR_VERSION
    assert dev.counters()["frames"] == 2


def test_lost_frame_is_the_controllers_nan_sample(clib, header, tmp_path):
    """A gap makes the target run exactly what the C controller does with a NaN sample."""
    from rfpt.export import HostController, build_host_library

    host = HostController(build_host_library(header, "double", tmp_path))
    state = host.new_state()
    dev = _device(clib)
    nominal = (0.0, 15.0, 0.0)
    samples = [0.0, 1e-3, 4e-3, 9e-3, 1.6e-2, 2.5e-2]
    seqs = [0, 1, 2, 4, 5]  # frame 3 lost
    got = {}
    for s in seqs:
        c = proto.Cycle(s, s * 1e-3, 1e-3, (proto.JointSample(samples[s], *nominal),))
        (r,) = _replies(dev.feed(proto.frame(c.encode())))
        got[s] = r.u[0]
    for s in range(6):
        u = host.step(state, float("nan") if s == 3 else samples[s], *nominal)
        if s in got:
            assert got[s] == u


def test_parameter_update_applies_and_refuses(clib):
    dev = _device(clib)

    def send(seq, param):
        c = proto.Cycle(seq, 0.0, 1e-3, (proto.JointSample(0.01, 0.0, 0.0, 0.0),), (param,))
        return _replies(dev.feed(proto.frame(c.encode())))[0]

    assert send(0, (P_K_C, 2.0e5)).flags & proto.FLAG_PARAM_APPLIED
    assert send(1, (P_DT, 2.0e-3)).flags & proto.FLAG_PARAM_REJECTED   # dt: structure, fixed
    assert send(2, (P_B_C, 0.5)).flags & proto.FLAG_PARAM_REJECTED     # B_c must be +-1
    assert send(3, (P_A_C, float("nan"))).flags & proto.FLAG_PARAM_REJECTED
    assert send(4, (1000, 1.0)).flags & proto.FLAG_PARAM_REJECTED      # past the block
    c = proto.Cycle(5, 0.0, 1e-3, (proto.JointSample(0.01, 0.0, 0.0, 0.0),),
                    ((P_K_C, 3.0e5), (P_ORDER, 99.0)))  # K_c with the order: all or nothing
    assert _replies(dev.feed(proto.frame(c.encode())))[0].flags & proto.FLAG_PARAM_REJECTED


def _params_run(dev, seqs, update_at=None, update=(), y0=0.0):
    """Cycles ``seqs`` of a sine through the device (an update at ``update_at``); returns the
    replies."""
    out = []
    for k in seqs:
        t = k * 1e-3
        y = 0.09 * math.sin(10 * t) + y0  # within the scenario's max_jump guard
        nom = (0.1 * math.sin(10 * t), math.cos(10 * t), -10 * math.sin(10 * t))
        c = proto.Cycle(k, t, 1e-3, (proto.JointSample(y, *nom),),
                        update if k == update_at else ())
        (r,) = _replies(dev.feed(proto.frame(c.encode())))
        out.append(r)
    return out


@pytest.mark.parametrize("update", [
    ((G2, 0.0),),                  # gains[order-1] = 0 (eq. 14 would divide by it)
    ((G1, -768.0),),               # a negative gain
    ((G0, 48.0), (G1, 768.0), (G2, -1.0)),  # with good ones: all or nothing
    ((P_K_C, -1.0e5),), ((P_A_C, 0.0),),   # K_c, A_c not > 0
    ((G2, float("inf")),), ((P_ORDER, 9.0),),  # a non-finite gain; the order is not updatable
], ids=["last-gain-zero", "negative-gain", "mixed", "k_c", "a_c", "inf", "order"])
def test_refused_update_leaves_the_controller_running(clib, update):
    """An update the C check refuses is answered PARAM_REJECTED and changes nothing: the
    outputs go on changing, finite, bit-equal to the run without any update (before the fix a
    zero gain was applied and every later cycle was NONFINITE_OUTPUT with the output frozen)."""
    plain = _params_run(_device(clib), range(60))
    dev = _device(clib)
    got = _params_run(dev, range(60), update_at=20, update=update)
    assert got[20].flags & proto.FLAG_PARAM_REJECTED
    assert not got[20].flags & proto.FLAG_PARAM_APPLIED
    u = np.array([r.u[0] for r in got])
    assert np.all(np.isfinite(u)) and np.all(np.diff(u[20:]) != 0)
    assert all(r.fault == (0,) for r in got[1:])
    assert [r.u for r in got] == [r.u for r in plain]


def test_reset_restores_the_compiled_block_and_info_reports_the_block_in_force(clib):
    """After an applied update, HELLO reports the fingerprint of the block in force (the host's
    rfpt.export.fingerprint of the updated packed parameters, bit for bit in double); RESET
    restores the compiled block: its fingerprint, its gains, and the outputs of a fresh
    target."""
    from rfpt.export import fingerprint, packed_parameters
    from rfpt.pil._api import _check_target

    sc = load_scenario("vdp_double_compartment_noisy")
    p0 = packed_parameters(sc.controller)
    compiled = fingerprint(p0)
    dev = _device(clib)
    c_fp, gains0 = dev.parameters()
    assert c_fp == compiled  # the C SHA-256 of the packed block is Python's
    (info,) = _replies(dev.feed(proto.frame(proto.hello(1))))
    assert info.fingerprint == compiled
    fresh = _params_run(_device(clib), range(40))
    new_gains = ((G0, 60.0), (G1, 1200.0), (G2, 8000.0))  # lambda = 20
    got = _params_run(dev, range(40), update_at=10, update=new_gains)
    assert got[10].flags & proto.FLAG_PARAM_APPLIED
    assert list(dev.parameters()[1][:3]) == [60.0, 1200.0, 8000.0]
    (info,) = _replies(dev.feed(proto.frame(proto.hello(2))))
    p1 = p0.copy()
    p1[G0:G2 + 1] = [60.0, 1200.0, 8000.0]
    assert info.fingerprint == fingerprint(p1) != compiled
    with pytest.raises(Exception, match="the target runs configuration"):
        _check_target(sc, info, "double")  # a host refuses a target running altered gains
    (info,) = _replies(dev.feed(proto.frame(proto.reset(3))))
    assert info.fingerprint == compiled
    _check_target(sc, info, "double")
    assert np.array_equal(dev.parameters()[1], gains0)
    assert [r.u for r in _params_run(dev, range(40))] == [r.u for r in fresh]


LINK_BEHAVIOURS = ["RefusedUpdateKeepsTheControllerRunning", "ResetRestoresTheCompiledBlock",
                   "BadCompiledBlockRefusedAtInit", "OnlyTheTunableEntriesUpdate"]


@pytest.fixture(scope="module")
def link_behaviour(header, tmp_path_factory) -> Path:
    """firmware/link/link_behaviour.c under AddressSanitizer and UndefinedBehaviorSanitizer."""
    from rfpt.pil._build import FUZZ_CFLAGS

    out = tmp_path_factory.mktemp("link-behaviour")
    shutil.copyfile(header, out / "rfpt_config.h")
    exe = out / "link_behaviour"
    proc = subprocess.run(["gcc", *FUZZ_CFLAGS, f"-I{FW / 'include'}", f"-I{FW / 'link'}",
                           f"-I{out}", str(FW / "src" / "rfpt.c"),
                           str(FW / "link" / "rfpt_link.c"),
                           str(FW / "link" / "link_behaviour.c"), "-o", str(exe), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0 and "sanitize" in proc.stderr:
        pytest.skip(f"gcc cannot build with the sanitizers: {proc.stderr.strip()[:200]}")
    assert proc.returncode == 0, proc.stderr
    listed = subprocess.run([str(exe), "--list"], capture_output=True, text=True).stdout
    assert listed.split() == LINK_BEHAVIOURS
    return exe


@pytest.mark.parametrize("name", LINK_BEHAVIOURS)
def test_link_behaviour_under_the_sanitizers(link_behaviour, name):
    """In C under ASan/UBSan: an update refused over the link (gains[order-1] = 0, a negative
    gain, all-or-nothing) leaves the output changing, finite and equal to a link without it;
    RESET then INFO gives the compiled fingerprint and the compiled gains (and HELLO before it
    the fingerprint of the updated block, as the C SHA-256 computes it); a compiled block that
    fails the check is refused by rfpt_link_init."""
    proc = subprocess.run([str(link_behaviour), name], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr


def test_version_mismatch_is_reported_by_a_target_of_another_version(header, tmp_path):
    lib = HostLinkLibrary(build_host_link(header, "double", tmp_path,
                                          extra_flags=("-DRFPT_LINK_VERSION=9",)))
    dev = DeviceSimulator(lib.lib._name, fd=-1)
    reader = proto.FrameReader()
    (payload,) = reader.feed(dev.feed(proto.frame(proto.hello())))
    with pytest.raises(proto.VersionMismatch, match="target speaks version 9, this host "
                                                     f"version {proto.VERSION}"):
        proto.decode(payload)


def test_fuzzed_frame_parser_has_no_sanitizer_report(header, tmp_path):
    """Random streams, mutated frames and CRC-valid random payloads (a quarter of the CYCLEs
    with parameter updates, half of them values the check refuses): no sanitizer report, every
    answer a valid frame, every command of a REPLY finite."""
    exe = build_fuzzer(header, tmp_path)
    proc = subprocess.run([str(exe), str(FUZZ_STREAMS), "20261215"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr
    assert f"{FUZZ_STREAMS} streams" in proc.stdout
    m = [int(x) for x in proc.stdout.split("(")[1].split(")")[0].split() if x.isdigit()]
    rejected, run = m
    assert rejected > 10_000 and run > 1_000  # both paths were exercised
    # the corruption measurement under the sanitizers too (shorter)
    proc = subprocess.run([str(exe), "--corrupt", "20000", "7"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "20000 corrupted frames" in proc.stdout and "0 acted on" in proc.stdout


def test_ten_million_corrupted_frames_none_acted_on(header, tmp_path):
    """The frame check measured (docs/protocol.md §1): 10^7 valid frames of every type and
    length, each with 2 to 8 bytes substituted, into a link that would run any valid one:
    not one passes the CRC-32 (CRC-16 let 2 of 3,000,000 through, issue 21)."""
    exe = build_fuzzer(header, tmp_path, sanitize=False)
    proc = subprocess.run([str(exe), "--corrupt", str(CORRUPTED_FRAMES), "20261217"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    m = re.search(r"(\d+) corrupted frames \((\d+) bytes, ([\d.]+) bytes substituted per frame\), "
                  r"(\d+) passed the CRC, (\d+) acted on", proc.stdout)
    assert m, proc.stdout
    frames, _, per_frame, undetected, acted = m.groups()
    assert int(frames) == CORRUPTED_FRAMES and 4.9 < float(per_frame) < 5.1
    assert int(undetected) == 0 and int(acted) == 0


@pytest.mark.parametrize("index, value", [(P_K_C, 2.0e5), (P_A_C, 4.0e-6), (P_B_C, 1.0),
                                          (MODEL0, 120.0), (G1, 500.0)],
                         ids=["k_c", "a_c", "b_c", "model", "gain"])
def test_parameter_update_is_the_python_parameter_of_that_index(clib, index, value):
    """An update of packed index i changes what Python's parameter i changes: the same
    outputs, bit for bit, as the Python controller whose array is changed at that cycle and
    carried over bumplessly (rfpt_rederive, as Controller.update does; for the gains, the
    error integral absorbs the change, which needs the previous block readable on the
    target: the link builds the update in a second copy)."""
    from _step_call import step_call
    from rfpt.controllers._api import model_argument
    from rfpt.controllers._dispatch import CONTROLLER_RFPT
    from rfpt.controllers._rfpt_config import rfpt_initial_state
    from rfpt.controllers._rfpt_start import rfpt_rederive

    cfg = load_scenario("vdp_double_compartment_noisy").controller
    p = cfg.pack()
    s = rfpt_initial_state(1)
    fn = model_argument(cfg)
    u = np.zeros(1)
    dev = _device(clib)
    rng = np.random.default_rng(index)
    for k in range(40):
        t = k * 1e-3
        y = 1.5 * math.sin(10 * t) + 1e-3 * rng.standard_normal()
        nom = (1.5 * math.sin(10 * t), 15 * math.cos(10 * t), -150 * math.sin(10 * t))
        update = ((index, value),) if k == 20 else ()
        c = proto.Cycle(k, t, 1e-3, (proto.JointSample(y, *nom),), update)
        (r,) = _replies(dev.feed(proto.frame(c.encode())))
        if update:
            assert r.flags & proto.FLAG_PARAM_APPLIED
            p_new = p.copy()
            p_new[index] = value
            rfpt_rederive(p, p_new, s)  # the bumpless carry-over of Controller.update
            p = p_new
        z = np.zeros(1)
        step_call(CONTROLLER_RFPT, p, s, np.array([y]), z, z, *(np.array([x]) for x in nom), u,
                  fn)
        assert r.u[0] == u[0], (index, k)


@pytest.mark.parametrize("name, value", [("lambda", 12.0), ("lambda", 40), ("k_c", 3.0e5)])
def test_set_update_applies_atomically_like_controller_update(clib, name, value):
    """``--set NAME=VALUE`` (rfpt.pil._updates): every packed entry the config change touches
    (lambda: all gains of eq. 14) goes in one frame and is applied together; the outputs equal,
    bit for bit, a Python rfpt.Controller whose update() runs at the same cycle."""
    from rfpt import Controller
    from rfpt.pil._updates import ParamUpdate, resolve

    cfg = load_scenario("vdp_double_compartment_noisy").controller
    ctrl = Controller(cfg)
    pending = resolve(cfg, ParamUpdate(name, value, 20))
    assert pending.accepted is None and 1 <= len(pending.entries) <= proto.MAX_PARAMS
    if name == "lambda":
        assert len(pending.entries) == cfg.order  # the gains only
    dev = _device(clib)
    rng = np.random.default_rng(11)
    for k in range(60):
        t = k * 1e-3
        y = 1.5 * math.sin(10 * t) + 1e-3 * rng.standard_normal()
        nom = (1.5 * math.sin(10 * t), 15 * math.cos(10 * t), -150 * math.sin(10 * t))
        entries = pending.entries if k == 20 else ()
        c = proto.Cycle(k, t, 1e-3, (proto.JointSample(y, *nom),), entries)
        (r,) = _replies(dev.feed(proto.frame(c.encode())))
        if entries:
            assert r.flags & proto.FLAG_PARAM_APPLIED
            ctrl.update(**{"lambda_" if name == "lambda" else name: value})
        u = ctrl.step(y, *nom)
        assert r.u[0] == u, k
