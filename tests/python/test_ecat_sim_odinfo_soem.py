"""The arm's two descriptions of its object dictionary against what SOEM reads over the wire.

``iaac sim --iface`` serves the arm in a network namespace; pysoem (SOEM) reads every device's
dictionary by SDO Information (``slave.od``: Get OD List, Get Object Description, Get Entry
Description) and must find exactly the objects, names, data types, entries and access words the
dictionary source holds (``iaac.emulate.ethercat.dictionaries()``, generated from the devices,
not a copy). ``iaac sim --esi DIR`` writes the ESI file, parsed with lxml: its identities and
PDOs are those the SII (read over the wire, word by word) and SDO uploads report, and its
dictionary (names, types, bit sizes, access and PDO flags) is the SDO Information listing. No
package ships ETG.2000's XSD, so the file's structure is checked element by element. Last,
Wireshark's EtherCAT dissector (tshark) decodes every SDO Information message of the recorded
exchange without one malformed frame. Needs root for the namespace; skipped outside CI.
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from netns import namespaced_veth, tshark_lines

pysoem = pytest.importorskip("pysoem")
etree = pytest.importorskip("lxml.etree")

from iaac.emulate.ethercat import dictionaries  # noqa: E402

#: SOEM keeps names of at most 40 characters (EC_MAXNAME).
SOEM_MAXNAME = 40


def _text(v: bytes | str) -> str:
    return v.decode() if isinstance(v, bytes) else v


@pytest.fixture(scope="module")
def bus(tmp_path_factory):
    """The arm served by ``iaac sim --pcap`` in a namespace, brought to PRE-OP by pysoem."""
    with namespaced_veth("ecod", "eom", "eos") as (ns, host, peer):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        pcap = tmp_path_factory.mktemp("odinfo") / "odinfo.pcap"
        cmd = ["ip", "netns", "exec", ns, sys.executable, "-m", "iaac", "sim", "--iface", peer]
        cmd += ["--pcap", str(pcap)]
        proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
        assert proc.stderr is not None
        try:
            first = proc.stderr.readline()
            assert f"8 SubDevices on interface {peer}" in first, first
            m = pysoem.Master()
            m.open(host)
            try:
                assert m.config_init() == 8
                yield SimpleNamespace(master=m, proc=proc, pcap=pcap)
            finally:
                m.close()
        finally:
            proc.kill()
            proc.communicate(timeout=10)


def _sdo_info(slave) -> dict[int, tuple[str, int, int, dict[int, tuple[str, int, int, int]]]]:
    """``slave.od`` as index → (name, data type, object code, {sub: (name, type, bits, access)})."""
    listing = {}
    for o in slave.od:
        entries = {
            sub: (_text(e.name), e.data_type, e.bit_length, e.obj_access)
            for sub, e in enumerate(o.entries)
            if _text(e.name)  # SOEM asks for every subindex up to the highest; gaps answer none
        }
        listing[o.index] = (_text(o.name), o.data_type, o.object_code, entries)
    _drain_errors(slave)
    return listing


def _drain_errors(slave) -> None:
    """SOEM keeps each SDO Information error it got (the subindex gaps of 0x1C32/0x1C33) on its
    error list; pysoem's next SDO upload raises them one by one, and asserts they are the slave's
    own: drain them before the next slave."""
    for _ in range(100):
        try:
            slave.sdo_read(0x1000, 0)
            return
        except Exception as exc:  # noqa: BLE001 (pysoem raises a plain Exception for it)
            # EC_ERR_TYPE_SDOINFO_ERROR is SOEM's error type 4.
            assert "Etype: 4" in str(exc), exc
            continue
    raise AssertionError("SOEM's error list does not drain")


def _source(product: int) -> dict[int, tuple[str, int, int, dict[int, tuple[str, int, int, int]]]]:
    """The same shape from the dictionary source, names cut where SOEM cuts them."""
    out = {}
    for index, name, data_type, code, entries in dictionaries()[product]:
        subs = {sub: (n[:SOEM_MAXNAME], t, bits, access) for sub, n, t, bits, access in entries}
        # A VAR has no entry list in SOEM's view: its one entry is the object.
        out[index] = (name[:SOEM_MAXNAME], data_type, code, subs if code != 7 else {})
    return out


def test_sdo_information_lists_every_object_of_every_device_as_the_source_holds(bus):
    seen = {}
    for s in bus.master.slaves:
        listing = _sdo_info(s)
        assert listing == _source(s.id), f"{s.name}"
        seen[s.id] = listing
    drive = seen[0x402]
    assert drive[0x6041][:3] == ("statusword", 0x0006, 7)
    assert drive[0x1018][2] == 9 and drive[0x607D][2] == 8
    assert drive[0x1600][3][1] == ("mapping entry", 0x0007, 32, 0x000F)
    # 0x1C32's subindices 7, 8 do not exist: SOEM's per-subindex reads got the info error.
    assert 7 not in drive[0x1C32][3] and 0x20 in drive[0x1C32][3]
    assert seen[0x6][0x6000][3][1] == ("channel", 0x0004, 32, 0x0087)


def _sii_words(slave, upto: int = 0x400) -> list[int]:
    words: list[int] = []
    for address in range(0, upto, 2):
        words += struct.unpack("<HH", slave.eeprom_read(address))
        if len(words) > 0x42 and 0xFFFF in _categories_end(words):
            break
    return words


def _categories_end(words: list[int]) -> list[int]:
    at, kinds = 0x40, []
    while at + 1 < len(words):
        kinds.append(words[at])
        if words[at] == 0xFFFF:
            break
        at += 2 + words[at + 1]
    return kinds


def _sii_pdos(
    words: list[int],
) -> dict[str, list[tuple[int, str, list[tuple[int, int, int, str]]]]]:
    """The TxPDO/RxPDO categories, names resolved through the Strings category."""
    data = b"".join(struct.pack("<H", w) for w in words)
    strings: list[str] = []
    pdos: dict[str, list[tuple[int, str, list[tuple[int, int, int, str]]]]] = {
        "TxPdo": [],
        "RxPdo": [],
    }
    at = 0x40
    while words[at] != 0xFFFF:
        kind, size = words[at], words[at + 1]
        body = data[2 * (at + 2) : 2 * (at + 2 + size)]
        if kind == 10:
            i = 1
            for _ in range(body[0]):
                strings.append(body[i + 1 : i + 1 + body[i]].decode())
                i += 1 + body[i]
        if kind in (50, 51):
            name = lambda k: strings[k - 1] if k else ""  # noqa: E731
            i = 0
            while i + 8 <= len(body):
                index, n, pdo_name = struct.unpack_from("<H", body, i)[0], body[i + 2], body[i + 5]
                entries = []
                for k in range(n):
                    e = i + 8 + 8 * k
                    entries.append(
                        (
                            struct.unpack_from("<H", body, e)[0],
                            body[e + 2],
                            body[e + 5],
                            name(body[e + 3]),
                        )
                    )
                pdos["TxPdo" if kind == 50 else "RxPdo"].append((index, name(pdo_name), entries))
                i += 8 + 8 * n
        at += 2 + size
    return pdos


#: ETG.2000's names of the CoE basic types (ETG.1000.6 Table 63 codes).
ESI_TYPES = {
    1: "BOOL",
    2: "SINT",
    3: "INT",
    4: "DINT",
    5: "USINT",
    6: "UINT",
    7: "UDINT",
    8: "REAL",
}


def _esi_type(code: int, bits: int) -> str:
    return ESI_TYPES.get(code) or f"STRING({bits // 8})"


def _esi_flags(access: int) -> tuple[str, str | None, str | None]:
    """The ESI's (Access, WriteRestrictions, PdoMapping) of an SDO Information access word."""
    read, write = access & 0x07, access & 0x38
    text = "ro" if not write else ("rw" if read else "wo")
    return text, "PreOp" if write == 0x08 else None, {0x40: "R", 0x80: "T"}.get(access & 0xC0)


def _flags_of(item) -> tuple[str, str | None, str | None]:
    access = item.find("Flags/Access")
    return access.text, access.get("WriteRestrictions"), item.findtext("Flags/PdoMapping")


def _hex(text: str) -> int:
    assert text.startswith("#x"), text
    return int(text[2:], 16)


def _esi_pdos(device) -> dict[str, list[tuple[int, str, list[tuple[int, int, int, str]]]]]:
    out: dict[str, list[tuple[int, str, list[tuple[int, int, int, str]]]]] = {
        "TxPdo": [],
        "RxPdo": [],
    }
    for tag in out:
        for p in device.findall(tag):
            entries = [
                (
                    _hex(e.findtext("Index")),
                    int(e.findtext("SubIndex")),
                    int(e.findtext("BitLen")),
                    e.findtext("Name"),
                )
                for e in p.findall("Entry")
            ]
            out[tag].append((_hex(p.findtext("Index")), p.findtext("Name"), entries))
    return out


def _sdo_pdos(slave) -> dict[str, list[tuple[int, list[tuple[int, int, int]]]]]:
    """The assigned PDOs and their mapping, uploaded by SDO."""
    u8 = lambda i, s: slave.sdo_read(i, s)[0]  # noqa: E731
    u32 = lambda i, s: struct.unpack("<I", slave.sdo_read(i, s))[0]  # noqa: E731
    out: dict[str, list[tuple[int, list[tuple[int, int, int]]]]] = {"TxPdo": [], "RxPdo": []}
    for assign in (0x1C12, 0x1C13):
        try:
            n = u8(assign, 0)
        except pysoem.SdoError:
            continue
        for k in range(1, n + 1):
            pdo = struct.unpack("<H", slave.sdo_read(assign, k))[0]
            raw = [u32(pdo, s) for s in range(1, u8(pdo, 0) + 1)]
            entries = [(r >> 16, (r >> 8) & 0xFF, r & 0xFF) for r in raw]
            out["RxPdo" if pdo < 0x1A00 else "TxPdo"].append((pdo, entries))
    return out


def test_the_esi_file_is_the_sii_the_sdo_uploads_and_the_sdo_information_listing(bus, tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "iaac", "sim", "--esi", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    root = etree.parse(str(tmp_path / "IAAC-arm.xml")).getroot()
    assert root.tag == "EtherCATInfo"
    assert _hex(root.findtext("Vendor/Id")) == bus.master.slaves[0].man
    devices = root.findall("Descriptions/Devices/Device")
    by_product = {_hex(d.find("Type").get("ProductCode")): d for d in devices}
    assert sorted(by_product) == [0x6, 0x402]
    for s in (bus.master.slaves[0], bus.master.slaves[7]):
        d = by_product[s.id]
        assert (_hex(d.find("Type").get("RevisionNo")), d.findtext("Name")) == (s.rev, s.name)
        assert d.findtext("GroupType") == root.findtext("Descriptions/Groups/Group/Type")
        coe = d.find("Mailbox/CoE")
        assert (coe.get("SdoInfo"), coe.get("PdoAssign"), coe.get("PdoConfig")) == ("true",) * 3
        # PDOs: the SII over the wire, names included, and the mapping uploaded by SDO.
        esi = _esi_pdos(d)
        uploaded = {k: [(i, [e[:3] for e in es]) for i, _, es in v] for k, v in esi.items()}
        assert uploaded == _sdo_pdos(s)
        words = _sii_words(s)
        assert esi == _sii_pdos(words)
        assert int(d.findtext("Eeprom/ByteSize")) == (words[0x3E] + 1) * 128
        config = bytes.fromhex(d.findtext("Eeprom/ConfigData"))
        assert config == b"".join(struct.pack("<H", w) for w in words[:7])
        sms = [
            (_hex(m.get("StartAddress")), int(m.get("DefaultSize")), m.text)
            for m in d.findall("Sm")
        ]
        assert sms[0][:2] == (words[0x18], words[0x19]) and sms[1][:2] == (words[0x1A], words[0x1B])
        # The dictionary: every object with its name, type and entries, as SDO Information says.
        info = _sdo_info(s)
        objects = d.findall("Profile/Dictionary/Objects/Object")
        assert [_hex(o.findtext("Index")) for o in objects] == sorted(info)
        types = {t.findtext("Name"): t for t in d.findall("Profile/Dictionary/DataTypes/DataType")}
        var_bits = {o.index: (o.bit_length, o.entries) for o in s.od if o.object_code == 7}
        for o in objects:
            index = _hex(o.findtext("Index"))
            name, data_type, code, entries = info[index]
            assert o.findtext("Name")[:SOEM_MAXNAME] == name
            if code == 7:
                bits = int(o.findtext("BitSize"))
                assert bits == var_bits[index][0]
                assert (
                    o.findtext("Type") == _esi_type(data_type, bits) and o.findtext("Type") in types
                )
                continue
            subs = types[o.findtext("Type")].findall("SubItem")
            got = {
                int(x.findtext("SubIdx")): (
                    x.findtext("Name")[:SOEM_MAXNAME],
                    int(x.findtext("BitSize")),
                )
                for x in subs
            }
            assert got == {k: (v[0], v[2]) for k, v in entries.items()}
            for x in subs:
                _, sub_type, bits, access = entries[int(x.findtext("SubIdx"))]
                assert x.findtext("Type") == _esi_type(sub_type, bits)
                assert _flags_of(x) == _esi_flags(access), (hex(index), x.findtext("SubIdx"))
        _drain_errors(s)
    assert [dc.findtext("AssignActivate") for dc in by_product[0x402].findall("Dc/OpMode")] == [
        "#x0000",
        "#x0300",
    ]


def test_wiresharks_dissector_decodes_every_sdo_information_message(bus):
    """Runs last on the bus: stops ``iaac sim`` and reads its pcap with tshark."""
    bus.proc.send_signal(signal.SIGINT)
    _, err = bus.proc.communicate(timeout=10)
    assert bus.proc.returncode == 0, err
    assert tshark_lines(bus.pcap, "-Y", "_ws.malformed || _ws.expert.severity >= error") == []
    fields = ["-T", "fields", "-e", "ecat_mailbox.coe.sdoinfoopcode"]
    opcodes = {int(o, 0) & 0x7F for o in tshark_lines(bus.pcap, "-Y", "ecat_mailbox.coe", *fields)}
    # Requests 1, 3, 5 and their responses 2, 4, 6; 7 the error request for 0x1C32's gaps.
    assert opcodes >= {1, 2, 3, 4, 5, 6, 7}, opcodes
    names = tshark_lines(bus.pcap, "-T", "fields", "-e", "ecat_mailbox.coe.sdoinfoname")
    assert any("statusword" in n for n in names) and any("sample counter" in n for n in names)


@pytest.mark.parametrize("kind", ["missing", "file", "unwritable"])
def test_esi_into_a_bad_directory_is_one_line_and_exit_2(tmp_path, kind):
    targets = {"missing": tmp_path / "nope", "file": tmp_path / "file", "unwritable": Path("/proc")}
    target = targets[kind]
    if kind == "file":
        target.write_text("")
    run = subprocess.run(
        [sys.executable, "-m", "iaac", "sim", "--esi", str(target)], capture_output=True, text=True
    )
    assert run.returncode == 2
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert str(target) in run.stderr and "Traceback" not in run.stderr


def test_esi_with_an_option_for_serving_is_refused_in_one_line(tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "iaac", "sim", "--esi", str(tmp_path), "--fifo", "50"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "iaac sim: error: --esi takes no other option, got --fifo; allowed: --esi DIR alone"
    ], run.stderr
    assert not list(tmp_path.iterdir()), "nothing written"
