#!/usr/bin/env python3
"""Writes a rosbag2 sqlite3 (.db3) bag from the CDR messages write_bag.mjs dumped, with
Python's own sqlite3 module: the tables rosbag2's sqlite3 storage creates (schema 3).

    python3 write_db3.py DUMP_DIR OUT.db3 [DUMP_DIR OUT.db3 ...]

(several pairs: one process for every .db3 of a test run.)
"""
import json
import os
import sqlite3
import sys

# The tables of rosbag2's sqlite3 storage (schema 3). sqlite keeps each CREATE statement's
# text in the file: this text, spaces included, is part of the bag's bytes.
TABLES = (
    """
    CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
    INSERT INTO schema VALUES (3, 'humble');
    CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL,
                          metadata TEXT NOT NULL);
    CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                        serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
    CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
                          timestamp INTEGER NOT NULL, data BLOB NOT NULL);
    CREATE INDEX timestamp_idx ON messages (timestamp ASC);
    """
)


def write_db3(dump, out):
    messages = json.load(open(os.path.join(dump, "messages.json")))
    if os.path.exists(out):
        os.remove(out)
    db = sqlite3.connect(out)
    db.executescript(TABLES)
    topics = {}
    for m in messages:
        if m["topic"] not in topics:
            topics[m["topic"]] = len(topics) + 1
            db.execute("INSERT INTO topics VALUES (?, ?, ?, 'cdr', '')",
                       (topics[m["topic"]], m["topic"], m["type"]))
        data = open(os.path.join(dump, m["file"]), "rb").read()
        db.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
                   (topics[m["topic"]], int(m["t_ns"]), data))
    db.commit()
    db.close()


args = sys.argv[1:]
if not args or len(args) % 2:
    sys.exit("usage: write_db3.py DUMP_DIR OUT.db3 [DUMP_DIR OUT.db3 ...]")
for i in range(0, len(args), 2):
    write_db3(args[i], args[i + 1])
