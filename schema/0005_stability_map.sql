-- grainsweep store, version 5. Applied once, in one transaction, on top of
-- version 4; never edited after release.
--
-- The stability map (docs/model.md, "Stability on the contact network"):
-- `grainsweep stability --db FILE` stores one row per point, replacing a
-- point measured before; `grainsweep report` draws the map of its database.
CREATE TABLE stability_map (
    law                TEXT NOT NULL,
    e                  REAL NOT NULL,
    mu                 REAL NOT NULL,
    stiffness_scale    REAL NOT NULL,
    dt_pair            REAL NOT NULL,   -- s
    dt_network         REAL NOT NULL,   -- s
    dt_network_bound   REAL NOT NULL,   -- s
    dt_network_in_run  REAL NOT NULL,   -- s
    dt_stable          REAL NOT NULL,   -- s
    dt_unstable        REAL,            -- s, NULL when no trial was unstable
    failure            TEXT NOT NULL,
    trials             INTEGER NOT NULL,
    measured_at        TEXT NOT NULL,   -- UTC, ISO 8601
    PRIMARY KEY (law, e, mu, stiffness_scale)
) STRICT;

-- A checkpoint carries the wall time the job has taken up to it, so that a
-- resumed job's results.wall_seconds sums every attempt (the engine's
-- snapshot holds only the exact state of the simulation).
ALTER TABLE checkpoints ADD COLUMN wall_seconds REAL NOT NULL DEFAULT 0;

INSERT INTO columns (relation, name, unit, meaning) VALUES
    ('checkpoints', 'wall_seconds', 's', 'wall time of the job''s stepping up to this checkpoint, over every attempt'),
    ('stability_map', 'law', NULL, 'contact law of the point'),
    ('stability_map', 'e', '-', 'restitution of every grain contact'),
    ('stability_map', 'mu', '-', 'friction of every grain contact'),
    ('stability_map', 'stiffness_scale', '-', 'grain stiffness scaling: E x s'),
    ('stability_map', 'dt_pair', 's', 'critical step of one isolated pair'),
    ('stability_map', 'dt_network', 's', 'critical step of the stiffest mode of the contact network at the start'),
    ('stability_map', 'dt_network_bound', 's', 'its Gershgorin bound'),
    ('stability_map', 'dt_network_in_run', 's', 'the smallest network estimate at the neighbour rebuilds of the run at dt_stable'),
    ('stability_map', 'dt_stable', 's', 'largest time step found stable by bisection'),
    ('stability_map', 'dt_unstable', 's', 'smallest time step found unstable, NULL if none was'),
    ('stability_map', 'failure', NULL, 'the guard that stopped the run at dt_unstable'),
    ('stability_map', 'trials', '-', 'trial runs made'),
    ('stability_map', 'measured_at', NULL, 'when the point was measured, UTC, ISO 8601');
