-- evtelem central archive (PostgreSQL), version 1. Applied by pipeline/pgarchive.c in order
-- under evtelem_schema_version, each file in its own transaction; never edit a released file:
-- add 002_*.sql instead. Every row has one identity, (vehicle_id, session, seq): the car's
-- MQTT vehicle id, the session id of the car's archive, and the message's sequence number in
-- that session (docs/fleet.md). Inserts are idempotent (ON CONFLICT DO NOTHING), so a QoS 1
-- redelivery or a second push changes nothing. The big tables are partitioned by month of ts
-- (UTC; a car without a clock sends monotonic seconds, which land in the *_unsynced
-- partition before 2000); evtelem_partition() makes a month's partition when a row needs it.
-- A partitioned table's keys must hold the partition column, so ts is in each key: a
-- message's ts is in its payload, and a redelivery has the same ts, so it meets its first copy.

-- Sessions: one row per (vehicle, session), made by the collector when the first message of
-- a session arrives; the summary comes with session/<id>/summary, the rest with evtelem push.
CREATE TABLE evtelem_sessions (
    vehicle_id    text NOT NULL,
    session       bigint NOT NULL,
    summary       jsonb,                 -- the session/<id>/summary message (or the car's)
    name          text,
    vehicle       text,                  -- the profile's name
    profile       text,
    profile_sets  text,                  -- "section.key=value" lines
    source        text,
    boot_id       text,
    start_mono_ns bigint,
    end_mono_ns   bigint,
    start_ts      timestamptz,
    end_ts        timestamptz,
    first_seen    timestamptz NOT NULL DEFAULT now(),
    PRIMARY KEY (vehicle_id, session)
);

-- The live stream: one row per snapshot message (1 Hz by default), its JSON as sent.
CREATE TABLE evtelem_snapshots (
    vehicle_id  text NOT NULL,
    session     bigint NOT NULL,
    seq         bigint NOT NULL,
    ts          timestamptz NOT NULL,
    data        jsonb NOT NULL,
    received_at timestamptz NOT NULL DEFAULT now(),
    PRIMARY KEY (vehicle_id, session, seq, ts)
) PARTITION BY RANGE (ts);
CREATE TABLE evtelem_snapshots_unsynced PARTITION OF evtelem_snapshots
    FOR VALUES FROM (MINVALUE) TO ('2000-01-01 00:00:00+00');
CREATE INDEX evtelem_snapshots_vehicle_ts ON evtelem_snapshots (vehicle_id, ts);

-- Events (event/<name>): gps_lost, clock_step, bus_off, effect, ...
CREATE TABLE evtelem_events (
    vehicle_id  text NOT NULL,
    session     bigint NOT NULL,
    seq         bigint NOT NULL,
    ts          timestamptz NOT NULL,
    name        text NOT NULL,
    data        jsonb NOT NULL,
    received_at timestamptz NOT NULL DEFAULT now(),
    PRIMARY KEY (vehicle_id, session, seq, ts)
) PARTITION BY RANGE (ts);
CREATE TABLE evtelem_events_unsynced PARTITION OF evtelem_events
    FOR VALUES FROM (MINVALUE) TO ('2000-01-01 00:00:00+00');

-- Full rate (evtelem push): every aligned row of the car's archive with its model outputs;
-- seq is the row's position in its session (0 = the first row), mono_ns the car's clock.
CREATE TABLE evtelem_samples (
    vehicle_id     text NOT NULL,
    session        bigint NOT NULL,
    seq            bigint NOT NULL,
    ts             timestamptz NOT NULL,  -- utc_s, else the monotonic time (unsynced)
    mono_ns        bigint NOT NULL,
    utc_s          double precision,
    speed_mps      double precision,
    lat            double precision,
    lon            double precision,
    elevation_m    double precision,
    grade          double precision,
    heading_deg    double precision,
    wind_u_mps     double precision,
    wind_v_mps     double precision,
    air_temp_c     double precision,
    pressure_kpa   double precision,
    pack_v         double precision,
    pack_a         double precision,
    power_kw       double precision,
    energy_kwh     double precision,
    soc_pct        double precision,
    motor_rpm      double precision,
    battery_temp_c double precision,
    model_power_kw   double precision,
    model_current_a  double precision,
    model_energy_kwh double precision,
    model_soc_pct    double precision,
    soc_measured_current_pct double precision,
    model_range_km   double precision,
    residual_kw      double precision,
    residual_mean_kw double precision,
    residual_sd_kw   double precision,
    PRIMARY KEY (vehicle_id, session, seq, ts)
) PARTITION BY RANGE (ts);
CREATE TABLE evtelem_samples_unsynced PARTITION OF evtelem_samples
    FOR VALUES FROM (MINVALUE) TO ('2000-01-01 00:00:00+00');

-- Messages that could not be stored (not JSON, no seq, an unknown topic): kept with the
-- reason, so nothing the broker delivered is lost silently.
CREATE TABLE evtelem_rejected (
    id          bigserial PRIMARY KEY,
    topic       text NOT NULL,
    payload     bytea NOT NULL,
    reason      text NOT NULL,
    received_at timestamptz NOT NULL DEFAULT now()
);

-- The month partition of parent that holds t, made if missing. Called by the writers before
-- the transaction that inserts (creating a partition locks its parent; doing it inside the
-- insert's transaction could deadlock two writers). The advisory lock makes two writers that
-- need the same new month wait for one another; one that still finds it made is content.
CREATE FUNCTION evtelem_partition(parent text, t timestamptz) RETURNS void
LANGUAGE plpgsql AS $$
DECLARE
    lo timestamptz;
    part text;
BEGIN
    IF t < '2000-01-01 00:00:00+00' THEN
        RETURN; -- the unsynced partition
    END IF;
    lo := date_trunc('month', t AT TIME ZONE 'UTC') AT TIME ZONE 'UTC';
    part := parent || to_char(lo AT TIME ZONE 'UTC', '_YYYY_MM');
    IF to_regclass(part) IS NOT NULL THEN
        RETURN;
    END IF;
    PERFORM pg_advisory_xact_lock(hashtext(part));
    BEGIN
        EXECUTE format('CREATE TABLE IF NOT EXISTS %I PARTITION OF %I FOR VALUES FROM (%L) TO (%L)',
                       part, parent, lo, lo + interval '1 month');
    EXCEPTION WHEN duplicate_table OR unique_violation THEN
        NULL; -- made meanwhile by another writer whose catalog view was newer
    END;
END $$;

-- What people query: the fleet's latest snapshot per car, and each session with its counts.
CREATE VIEW evtelem_latest AS
    SELECT DISTINCT ON (vehicle_id) vehicle_id, session, seq, ts, data
    FROM evtelem_snapshots ORDER BY vehicle_id, ts DESC;

CREATE VIEW evtelem_session_counts AS
    SELECT s.vehicle_id, s.session, s.start_ts, s.end_ts,
           (SELECT count(*) FROM evtelem_snapshots n
             WHERE n.vehicle_id = s.vehicle_id AND n.session = s.session) AS snapshots,
           (SELECT count(*) FROM evtelem_events e
             WHERE e.vehicle_id = s.vehicle_id AND e.session = s.session) AS events,
           (SELECT count(*) FROM evtelem_samples r
             WHERE r.vehicle_id = s.vehicle_id AND r.session = s.session) AS samples,
           s.summary
    FROM evtelem_sessions s;
