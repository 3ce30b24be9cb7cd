-- evtelem archive, version 4: what a car's own bus says (issue 19). Every input a signal map
-- accepts reaches the aligned samples; NULL = not mapped, not measured, or stale.
--   speed_mps stays the vehicle's speed, now by precedence: the bus's, else the GPS's, else
--   the motor rpm through the profile's gearing; bus_speed_mps is the bus's own (a mapped
--   speed_kmh, or OBD-II PID 0D) when it gave one.
--   soc_pct is the bus's SOC (the BMS, or PID 5B), as before; air_temp_c, which no source
--   filled, now comes from a mapped air_temp_c.
ALTER TABLE samples ADD COLUMN bus_speed_mps REAL;
ALTER TABLE samples ADD COLUMN aux_kw REAL;            -- a measured accessory load, + = drawn
ALTER TABLE samples ADD COLUMN motor_current_a REAL;
ALTER TABLE samples ADD COLUMN motor_voltage_v REAL;
ALTER TABLE samples ADD COLUMN motor_temp_c REAL;
ALTER TABLE samples ADD COLUMN controller_temp_c REAL;
ALTER TABLE samples ADD COLUMN throttle_pct REAL;
ALTER TABLE samples ADD COLUMN regen REAL;             -- 0/1
ALTER TABLE samples ADD COLUMN brake REAL;             -- 0/1
ALTER TABLE samples ADD COLUMN reverse REAL;           -- 0/1
ALTER TABLE samples ADD COLUMN fault REAL;             -- 0/1
