-- evtelem archive, version 5: raw CAN frames in compressed blocks (issue 22). A frame stored as
-- a row of `frames` took 57-63 bytes (its row, its index entry, the page overhead): more than
-- the candump text. A block holds up to 4,096 frames or 2 s of a session, in the order they
-- were read, as columns (decoders/frameblock.h: time deltas, an id dictionary, flags, lengths,
-- payloads grouped by id) compressed with zstd: about 4.6 bytes a frame on a busy bus
-- (bench/raw.sh). One row per block, so a frame costs no row, index entry or page of its own.
--   first_ns, last_ns: the earliest and latest receive time in the block (a range query reads
--   only the blocks that overlap it: the index); frames: how many; ids: the distinct ids it
--   holds (4-byte little-endian words, id | 0x80000000 for 29 bits | 0x40000000 for an error
--   frame, in order of first appearance), so a query by id skips the rest; ifaces: the
--   interfaces, comma-separated; codec 1: frameblock's columns, then zstd; raw_bytes: the
--   columns' size before zstd.
-- The rows an earlier build stored in `frames` stay there and stay readable: `evtelem export
-- --format candump`, `evtelem decode --db` and the SQL function read both (docs/pipeline.md);
-- new frames go to blocks only. Nothing is converted: an old session keeps its rows as they are.
CREATE TABLE frame_blocks (
    session   INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    first_ns  INTEGER NOT NULL,
    last_ns   INTEGER NOT NULL,
    frames    INTEGER NOT NULL,
    ids       BLOB NOT NULL,
    ifaces    TEXT NOT NULL,
    codec     INTEGER NOT NULL,
    raw_bytes INTEGER NOT NULL,
    data      BLOB NOT NULL
);
CREATE INDEX frame_blocks_session_time ON frame_blocks(session, first_ns, last_ns);
