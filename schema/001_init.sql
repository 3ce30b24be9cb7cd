-- evtelem archive, version 1. Applied by daemon/store.c under PRAGMA user_version; never edit
-- a released file: add 002_*.sql instead. Times: mono_ns is CLOCK_MONOTONIC (or the log's
-- receive timeline) in nanoseconds; utc_s is UTC epoch seconds when known, NULL when not.

CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
) WITHOUT ROWID;

CREATE TABLE sessions (
    id           INTEGER PRIMARY KEY,
    name         TEXT,
    vehicle      TEXT NOT NULL,          -- the profile's name
    profile      TEXT,                   -- the profile spec (preset name or path)
    source       TEXT NOT NULL,          -- 'bundle:<path>', 'live'
    boot_id      TEXT,                   -- with mono_ns, identifies the clock
    start_mono_ns INTEGER NOT NULL,
    end_mono_ns   INTEGER,               -- NULL while open
    start_utc_s  REAL,
    end_utc_s    REAL,
    summary      TEXT                    -- JSON, written on close
);

-- Raw inputs, optional, for decoding again later.
CREATE TABLE frames (
    session  INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    mono_ns  INTEGER NOT NULL,
    iface    TEXT NOT NULL,
    can_id   INTEGER NOT NULL,           -- with CAN_EFF_FLAG (bit 31) for 29-bit ids
    flags    INTEGER NOT NULL DEFAULT 0, -- 1 RTR, 2 FD, 4 error frame, FD BRS/ESI << 4
    data     BLOB NOT NULL
);
CREATE INDEX frames_session_time ON frames(session, mono_ns);

CREATE TABLE lines (
    session  INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    mono_ns  INTEGER NOT NULL,
    source   TEXT NOT NULL,              -- 'gps', 'wind'
    line     TEXT NOT NULL
);
CREATE INDEX lines_session_time ON lines(session, mono_ns);

-- Decoded signals as they arrived: one row per value.
CREATE TABLE signals (
    session  INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    mono_ns  INTEGER NOT NULL,
    name     TEXT NOT NULL,              -- model input name, e.g. 'pack_voltage_v'
    value    REAL NOT NULL
);
CREATE INDEX signals_session_time ON signals(session, mono_ns);

-- The aligned timeline (default 10 Hz). NULL = not measured, or stale.
CREATE TABLE samples (
    session       INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    mono_ns       INTEGER NOT NULL,
    utc_s         REAL,
    speed_mps     REAL,
    lat           REAL,
    lon           REAL,
    elevation_m   REAL,
    grade         REAL,                  -- rise over run, from the smoothed elevation
    heading_deg   REAL,
    wind_u_mps    REAL,                  -- wind as a vector: east
    wind_v_mps    REAL,                  -- north
    air_temp_c    REAL,
    pressure_kpa  REAL,
    pack_v        REAL,
    pack_a        REAL,                  -- + = discharge
    power_kw      REAL,
    energy_kwh    REAL,
    soc_pct       REAL,
    motor_rpm     REAL,
    battery_temp_c REAL,
    PRIMARY KEY (session, mono_ns)
) WITHOUT ROWID;

-- Shadow-mode model outputs beside each aligned sample.
CREATE TABLE model (
    session          INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    mono_ns          INTEGER NOT NULL,
    power_kw         REAL,
    current_a        REAL,
    energy_kwh       REAL,
    soc_pct          REAL,               -- the model's SOC from its predicted current
    soc_measured_current_pct REAL,       -- ch. 3 estimate from the measured current
    range_km         REAL,
    residual_kw      REAL,
    residual_mean_kw REAL,               -- rolling statistics of the residual
    residual_sd_kw   REAL,
    PRIMARY KEY (session, mono_ns)
) WITHOUT ROWID;

CREATE TABLE events (
    session  INTEGER REFERENCES sessions(id) ON DELETE CASCADE,
    mono_ns  INTEGER NOT NULL,
    utc_s    REAL,
    name     TEXT NOT NULL,              -- 'gps_lost', 'gps_regained', 'clock_step', 'bus_off', 'drop', ...
    detail   TEXT
);
CREATE INDEX events_session_time ON events(session, mono_ns);

-- MQTT messages not yet acknowledged by the broker (bounded; see daemon/store.c).
CREATE TABLE outbox (
    id       INTEGER PRIMARY KEY AUTOINCREMENT, -- never reused: the publisher resumes after an id
    topic    TEXT NOT NULL,
    payload  BLOB NOT NULL,
    qos      INTEGER NOT NULL,
    retain   INTEGER NOT NULL,
    mid      INTEGER                     -- libmosquitto message id once handed over
);
