-- evtelem archive, version 3: what a session's rows are, and who writes it (issue 15).
--   state: 'open' while it is written; 'complete'; 'truncated' (the archive could not take some
--   of its rows: its summary is computed from the rows it holds); 'interrupted' (its ingest or
--   daemon stopped before the end: SIGINT, SIGTERM, kill -9, a power cut; summary and extent
--   from its rows); 'deleting' (retention is deleting it a step at a time: its rows are going).
--   writer: "<boot id> <pid>" of the process writing an open session, so that a later start
--   tells a live writer from a dead one (kill -9, a power cut) before it closes the session.
ALTER TABLE sessions ADD COLUMN state TEXT NOT NULL DEFAULT 'complete';
ALTER TABLE sessions ADD COLUMN writer TEXT;
UPDATE sessions SET state = 'open' WHERE end_mono_ns IS NULL;
-- closed by an earlier build at the next start, or after a failed ingest: cut short
UPDATE sessions SET state = 'interrupted'
 WHERE summary LIKE '{"closed": "at the next start%' OR summary LIKE '{"error": "ingest failed"}';
-- bundle_hash: what `evtelem ingest` read, "fnv1a64:<hex>:<bytes>" over the bundle folder's
-- files (names, sizes, contents), so that a bundle stored completely is not stored again.
ALTER TABLE sessions ADD COLUMN bundle_hash TEXT;
CREATE INDEX sessions_bundle_hash ON sessions(bundle_hash);
-- session_ids: the highest session id ever given, so that an id is never given twice (an
-- INTEGER PRIMARY KEY takes the largest id + 1: once retention had deleted every session, the
-- next was 1 again, which the fleet's central archive, keyed by vehicle and session, already
-- holds). store.c's session insert takes last + 1; the trigger keeps last.
CREATE TABLE session_ids (last INTEGER NOT NULL);
INSERT INTO session_ids SELECT coalesce(max(id), 0) FROM sessions;
CREATE TRIGGER sessions_id_kept AFTER INSERT ON sessions
BEGIN
    UPDATE session_ids SET last = max(last, NEW.id);
END;
