-- evtelem archive, version 2: the profile overrides a session ran with (ingest's bundle.ini
-- [set], evtelemd.conf's [set]), one "section.key=value" per line, so that a later analysis
-- (evtelem residual --db) predicts with the same vehicle. NULL: none.
ALTER TABLE sessions ADD COLUMN profile_sets TEXT;
