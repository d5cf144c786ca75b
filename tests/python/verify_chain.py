"""Verify a SAMe recording's hash chain and Ed25519 signature independently of the Rust code,
from the layout in docs/recordings.md ("Hash chain and signature"): the Python `mcap`
package streams the data section (CRCs checked), `hashlib` recomputes the chain, and
`cryptography` checks the signatures.

Usage: verify_chain.py FILE [--trust HEX]

Prints a JSON object (state, records, checkpoints, fingerprint, public_key, head, and the
reason when it fails) and exits 0 when the chain and every signature hold (and, with --trust,
the file is signed by that key), else 1.
"""
import hashlib
import json
import struct
import sys

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from mcap.records import Attachment, Channel, DataEnd, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

CHAIN = b"same-chain-v1"
CARRIERS = {"same.checkpoint", "same.signature", "same.recovered"}


def s(text):
    b = text.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def blob(data):
    return struct.pack("<Q", len(data)) + hashlib.sha256(bytes(data)).digest()


def kv(m):
    out = struct.pack("<I", len(m))
    for k in sorted(m, key=lambda k: k.encode("utf-8")):
        out += s(k) + s(m[k])
    return out


def fields(record):
    """The opcode and chained fields of a record, or None for one the chain leaves out."""
    if isinstance(record, Schema):
        return 0x03, struct.pack("<H", record.id) + s(record.name) + s(record.encoding) + blob(record.data)
    if isinstance(record, Channel):
        return 0x04, (struct.pack("<HH", record.id, record.schema_id) + s(record.topic)
                      + s(record.message_encoding) + kv(record.metadata))
    if isinstance(record, Message):
        return 0x05, (struct.pack("<HIQQ", record.channel_id, record.sequence, record.log_time,
                                  record.publish_time) + blob(record.data))
    if isinstance(record, Attachment):
        return 0x09, (struct.pack("<QQ", record.log_time, record.create_time) + s(record.name)
                      + s(record.media_type) + blob(record.data))
    if isinstance(record, Metadata) and record.name not in CARRIERS:
        return 0x0C, s(record.name) + kv(record.metadata)
    return None


def signed_message(head, records, final):
    return CHAIN + b" signature" + head + struct.pack("<Q", records) + bytes([1 if final else 0])


def verify(path, trust):
    head = hashlib.sha256(CHAIN).digest()
    records = 0
    key = None
    signing = None
    checkpoints = 0
    final = None
    with open(path, "rb") as f:
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, DataEnd):
                break  # the summary section repeats schemas and channels: not in the chain
            if isinstance(record, Metadata) and record.name in ("same.checkpoint", "same.signature"):
                m = record.metadata
                if int(m["records"]) != records or bytes.fromhex(m["head"]) != head:
                    return {"state": "invalid", "records": records,
                            "reason": f"{record.name} for records 1..{m['records']} does not match the chain"}
                if key is not None:
                    is_final = record.name == "same.signature"
                    try:
                        key.verify(bytes.fromhex(m["signature"]), signed_message(head, records, is_final))
                    except (InvalidSignature, KeyError):
                        return {"state": "invalid", "records": records,
                                "reason": f"{record.name} signature over records 1..{records} does not verify"}
                checkpoints += 1
                if record.name == "same.signature":
                    final = head
                continue
            chained = fields(record)
            if chained is None:
                continue
            if final is not None:
                return {"state": "invalid", "records": records, "reason": "a record after the final signature"}
            opcode, body = chained
            head = hashlib.sha256(head + bytes([opcode]) + body).digest()
            records += 1
            if isinstance(record, Metadata) and record.name == "same.signing":
                signing = record.metadata
                if signing.get("state") == "signed":
                    key = Ed25519PublicKey.from_public_bytes(bytes.fromhex(signing["public_key"]))
    if signing is None or final is None:
        return {"state": "invalid", "records": records, "reason": "no same.signing or no final same.signature"}
    result = {"state": "signed" if key is not None else "unsigned", "records": records,
              "checkpoints": checkpoints, "head": final.hex(),
              "public_key": signing.get("public_key"), "fingerprint": signing.get("fingerprint")}
    if key is not None:
        fingerprint = hashlib.sha256(bytes.fromhex(signing["public_key"])).hexdigest()[:16]
        if fingerprint != signing.get("fingerprint"):
            return {"state": "invalid", "records": records, "reason": "the fingerprint is not the key's"}
    if trust is not None and signing.get("public_key") != trust:
        result["state"] = "untrusted"
    return result


def main():
    path = sys.argv[1]
    trust = None
    if len(sys.argv) > 3 and sys.argv[2] == "--trust":
        trust = sys.argv[3].strip().lower()
    try:
        result = verify(path, trust)
    except Exception as e:  # a CRC error or an unreadable record: the file is corrupt
        result = {"state": "corrupt", "reason": f"{type(e).__name__}: {e}"}
    print(json.dumps(result))
    ok = result["state"] == "signed" or (result["state"] == "unsigned" and trust is None)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
