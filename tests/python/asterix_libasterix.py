#!/usr/bin/env python3
"""Outside reference for boresight-asterix: decodes ASTERIX with PyPI `libasterix`
(Zoran Bosnjak, MIT) and prints every field it finds, so the Rust tests can compare
field by field. Random records come from the separate PyPI tool `ast-tool-py`
(`ast-tool-py ... random --seed N`).

Usage: asterix_libasterix.py OUT MODE ARGS..., one JSON object per line in OUT (see
`describe_datagram`):
  OUT decode  IN             IN: one hex datagram per line
  OUT random  CAT SEED COUNT ast-tool-py random records of CAT (34, 48, 62), >= COUNT records
  OUT capture FILE...        UDP payloads of pcap/pcapng files (read with scapy) and raw
                             ASTERIX files (.bin): per-datagram decoding as above

Editions: CAT034 1.29, CAT048 1.32, CAT062 1.21 (the latest libasterix 0.36.3 has).
"""
import json
import os
import shutil
import subprocess
import sys

from asterix.base import (Bits, RawDatablock, Element, Group, Extended, Repetitive,
                          Explicit, Compound, Item, Spare, ContentQuantity, ContentString,
                          ContentInteger, Signed, RuleVariationContextFree,
                          RuleContentContextFree, RuleVariationDependent)
import asterix.generated as gen

SPECS = {34: gen.Cat_034_1_29, 48: gen.Cat_048_1_32, 62: gen.Cat_062_1_21}
EDITIONS = {34: '1.29', 48: '1.32', 62: '1.21'}
REFS = {48: '1.13', 62: '1.3'}  # RE expansions ast-tool-py fills in, so RE gets exercised
# Items boresight decodes into typed fields: only these are walked field by field (the
# others are compared as bytes), which keeps the Python side fast.
TYPED = {
    34: {'010', '000', '030', '020', '041', '050', '060', '070', '100', '110', '120', '090',
         'RE', 'SP'},
    48: {'010', '140', '020', '040', '070', '090', '130', '220', '240', '250', '161', '042',
         '200', '170', '230', 'SP', 'RE'},
    62: {'010', '015', '070', '105', '100', '185', '060', '245', '380', '040', '080', '290',
         '136', '130', '135', '220', '340', 'RE', 'SP'},
}


def content_of(element):
    """Content object of an Element (context-dependent rules: their default content)."""
    rule = element._get_rule()
    if isinstance(rule, RuleContentContextFree):
        return rule._get_content()
    return rule._get_content(None)


class Out:
    """Flattened fields of one record: `nodes` raw values of elements, `groups` raw values
    of groups (and compound subfields' bytes in `sub`), `q` [value, unit] of quantities and
    signed integers, `s` text of strings."""
    __slots__ = ('nodes', 'groups', 'q', 's', 'sub')

    def __init__(self):
        self.nodes, self.groups, self.q, self.s, self.sub = {}, {}, {}, {}, {}


def walk_variation(var, path, o):
    if isinstance(var, Element):
        o.nodes[path] = var.as_uint()
        c = content_of(var)
        if isinstance(c, ContentQuantity):
            o.q[path] = [c._as_quantity(), c.cv_unit]
        elif isinstance(c, ContentInteger) and c.cv_signedness is Signed:
            o.q[path] = [c.as_integer(), '']
        elif isinstance(c, ContentString):
            o.s[path] = c.as_string()
    elif isinstance(var, Group):
        o.groups[path] = var.as_uint()
        for it in var.arg:
            walk_item(it, path, o)
    elif isinstance(var, Extended):
        for group in var.arg:
            for it in group:
                if it is not None:
                    walk_item(it, path, o)
    elif isinstance(var, Repetitive):
        o.nodes[path + '#'] = len(var.arg)
        for i, v in enumerate(var.arg):
            walk_variation(v, '%s[%d]' % (path, i), o)
    elif isinstance(var, Compound):
        for name, nsp in var.arg.items():
            o.sub[path + '.' + name] = nsp.unparse().to_bytes().hex()
            walk_rule(nsp.arg, path + '.' + name, o)
    elif isinstance(var, Explicit):
        o.nodes[path + '#'] = len(var.get_bytes())
    else:
        raise TypeError(type(var))


def walk_rule(rule, path, o):
    if isinstance(rule, RuleVariationContextFree):
        walk_variation(rule.arg, path, o)
    elif isinstance(rule, RuleVariationDependent):
        var = rule.__class__.cv_default_variation._parse(rule.bs)[0]
        walk_variation(var, path, o)
    else:
        raise TypeError(type(rule))


def walk_item(it, path, o):
    if isinstance(it, Spare):
        return
    nsp = it.arg
    walk_rule(nsp.arg, path + '.' + nsp.__class__.cv_name, o)


def describe_record(cat, rec):
    items = {}
    o = Out()
    typed = TYPED[cat]
    for name, nsp in rec.items_regular.items():
        items[name] = nsp.unparse().to_bytes().hex()
        if name in typed:
            walk_rule(nsp.arg, name, o)
    return {'raw': rec.unparse().to_bytes().hex(), 'items': items, 'nodes': o.nodes,
            'groups': o.groups, 'sub': o.sub, 'q': o.q, 's': o.s}


def describe_datagram(data):
    """Blocks framed one by one (cat, LEN) like boresight does, so a bad block does
    not hide the good ones before it; each block parsed by libasterix."""
    blocks = []
    off = 0
    while off < len(data):
        if len(data) - off < 3:
            blocks.append({'error': 'truncated block header'})
            break
        cat = data[off]
        n = (data[off + 1] << 8) | data[off + 2]
        if n < 3 or off + n > len(data):
            blocks.append({'cat': cat, 'error': 'bad block length %d' % n})
            break
        raw = RawDatablock.parse(Bits.from_bytes(data[off:off + n]))
        spec = SPECS.get(cat)
        if isinstance(raw, ValueError) or len(raw) != 1:
            blocks.append({'cat': cat, 'error': 'libasterix framing: %s' % raw})
        elif spec is None:
            blocks.append({'cat': cat, 'error': 'category not compared'})
        else:
            recs = spec.cv_uap.parse(raw[0].get_raw_records())
            if isinstance(recs, ValueError):
                blocks.append({'cat': cat, 'error': str(recs)})
            else:
                blocks.append({'cat': cat, 'records': [describe_record(cat, r) for r in recs]})
        off += n
    return {'data': data.hex(), 'blocks': blocks}


def mode_decode(inp, out):
    with open(inp) as f, open(out, 'w') as o:
        for line in f:
            line = line.strip()
            if line:
                o.write(json.dumps(describe_datagram(bytes.fromhex(line))) + '\n')


def mode_random(cat, seed, count, out):
    """Runs the ast-tool-py CLI (an endless generator) and reads datagrams until
    `count` records are in; each datagram holds 1 to 3 blocks of 1 to 5 records."""
    tool = os.path.join(os.path.dirname(sys.executable), 'ast-tool-py')
    if not os.path.exists(tool):
        tool = shutil.which('ast-tool-py')
    if tool is None:
        sys.exit('ast-tool-py not found next to %s nor on PATH: run scripts/setup-python.sh'
                 % sys.executable)
    cmd = [tool, '--simple-output', '--empty-selection', '--cat', str(cat), EDITIONS[cat]]
    if cat in REFS:
        cmd += ['--ref', str(cat), REFS[cat], '--expand', str(cat), 'RE']
    cmd += ['random', '--seed', str(seed), '--max-datablocks', '3', '--max-records', '5']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, bufsize=1 << 16)
    n = 0
    try:
        with open(out, 'w') as o:
            for line in proc.stdout:
                d = describe_datagram(bytes.fromhex(line.strip()))
                o.write(json.dumps(d) + '\n')
                n += sum(len(b.get('records', [])) for b in d['blocks'])
                if n >= count:
                    break
    finally:
        proc.kill()
        proc.wait()
    if n < count:
        sys.exit('ast-tool-py stopped after %d records' % n)


def udp_payloads(path):
    """(timestamp_ns, src, sport, dst, dport, payload) of every IPv4/UDP packet, by scapy."""
    from scapy.all import PcapReader, PcapNgReader, UDP, IP
    with open(path, 'rb') as f:
        magic = f.read(4)
    reader = PcapNgReader if magic == b'\x0a\x0d\x0d\x0a' else PcapReader
    out = []
    with reader(path) as pr:
        for p in pr:
            if IP in p and UDP in p:
                u = p[UDP]
                payload = bytes(u.payload)[:max(u.len - 8, 0)]  # drop Ethernet padding
                out.append((int(p.time * 10**9), p[IP].src, u.sport, p[IP].dst, u.dport, payload))
    return out


def mode_capture(out, files):
    with open(out, 'w') as o:
        for path in files:
            if path.endswith('.bin'):
                with open(path, 'rb') as f:
                    d = describe_datagram(f.read())
                d['file'] = os.path.basename(path)
                o.write(json.dumps(d) + '\n')
                continue
            for (t_ns, src, sport, dst, dport, payload) in udp_payloads(path):
                d = describe_datagram(payload)
                d.update({'file': os.path.basename(path), 't_ns': t_ns,
                          'src': '%s:%d' % (src, sport), 'dst': '%s:%d' % (dst, dport)})
                o.write(json.dumps(d) + '\n')


def main():
    out, mode, args = sys.argv[1], sys.argv[2], sys.argv[3:]
    if mode == 'decode':
        mode_decode(args[0], out)
    elif mode == 'random':
        mode_random(int(args[0]), int(args[1]), int(args[2]), out)
    elif mode == 'capture':
        mode_capture(out, args)
    else:
        sys.exit('unknown mode ' + mode)


if __name__ == '__main__':
    main()
