-- grainsweep store, version 1. Applied once, in one transaction; never edited
-- after release: later changes go into 0002_*.sql and onward.

-- A campaign is a named spec; its jobs are listed in campaign_jobs.
CREATE TABLE campaigns (
    id          INTEGER PRIMARY KEY,
    name        TEXT NOT NULL UNIQUE,
    spec_json   TEXT NOT NULL,           -- the spec as last run, canonical JSON
    created_at  TEXT NOT NULL,           -- UTC, ISO 8601
    updated_at  TEXT NOT NULL
) STRICT;

-- One simulation, identified by a hash of its fully resolved parameters and
-- the engine's model version. Swept parameters are columns (SI units).
CREATE TABLE jobs (
    id               TEXT PRIMARY KEY,
    model_version    TEXT NOT NULL,
    config_json      TEXT NOT NULL,      -- the engine's SimConfig, canonical JSON
    scene            TEXT NOT NULL,      -- scene label, e.g. 'small', 'paper'
    grains           INTEGER NOT NULL,
    v0               REAL NOT NULL,      -- m/s
    travel           REAL NOT NULL,      -- m
    seed             INTEGER NOT NULL,
    dt               REAL NOT NULL,      -- s
    law              TEXT NOT NULL,
    mu_gg            REAL NOT NULL,
    mu_gi            REAL NOT NULL,
    mu_gw            REAL NOT NULL,
    e_gg             REAL NOT NULL,
    e_gi             REAL NOT NULL,
    e_gw             REAL NOT NULL,
    mu_base_dyn_g    REAL NOT NULL,
    mu_base_stat_g   REAL NOT NULL,
    mu_base_dyn_i    REAL NOT NULL,
    v_threshold      REAL NOT NULL,      -- m/s
    total_steps      INTEGER NOT NULL,
    state            TEXT NOT NULL DEFAULT 'pending'
                     CHECK (state IN ('pending', 'running', 'done', 'failed', 'unstable', 'interrupted')),
    lease_owner      TEXT,               -- 'host:pid:nonce' of the process running it
    lease_expires_at REAL,               -- unix seconds
    progress_step    INTEGER NOT NULL DEFAULT 0,
    attempts         INTEGER NOT NULL DEFAULT 0,
    error            TEXT,
    created_at       TEXT NOT NULL,
    started_at       TEXT,
    finished_at      TEXT
) STRICT;

CREATE INDEX jobs_state ON jobs (state);

-- Which jobs a campaign holds and why: the base point, a one-at-a-time level
-- of one coefficient, or a point of a grid (grid_point: JSON of its values).
CREATE TABLE campaign_jobs (
    campaign_id  INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
    job_id       TEXT NOT NULL REFERENCES jobs (id),
    role         TEXT NOT NULL CHECK (role IN ('base', 'one_at_a_time', 'grid')),
    coefficient  TEXT NOT NULL DEFAULT '',   -- the coefficient varied (one_at_a_time)
    level        REAL,                       -- its value
    grid_point   TEXT NOT NULL DEFAULT '',
    PRIMARY KEY (campaign_id, job_id, role, coefficient, grid_point)
) STRICT;

CREATE INDEX campaign_jobs_job ON campaign_jobs (job_id);

-- Final figures of a finished job (the keys of `grainsweep sim --json`).
CREATE TABLE results (
    job_id                    TEXT PRIMARY KEY REFERENCES jobs (id),
    drag_mean                 REAL,   -- N
    drag_std                  REAL,   -- N
    drag_min                  REAL,   -- N
    drag_max                  REAL,   -- N
    lift_mean                 REAL,   -- N
    intruder_basal_friction   REAL,   -- N
    pull_mean                 REAL,   -- N
    z_mean                    REAL,
    rho_mean                  REAL,
    nonrattlers_mean          REAL,
    rattlers_mean             REAL,
    roi_z_mean                REAL,
    roi_rho_mean              REAL,
    roi_nonrattlers_mean      REAL,
    roi_rattlers_mean         REAL,
    held_fraction_mean        REAL,
    samples                   INTEGER NOT NULL,
    series_samples            INTEGER NOT NULL,
    steps                     INTEGER NOT NULL,
    dt_critical               REAL NOT NULL,  -- s
    dt_over_critical          REAL NOT NULL,
    dt_rayleigh               REAL NOT NULL,  -- s
    neighbor_rebuilds         INTEGER NOT NULL,
    wall_seconds              REAL NOT NULL,  -- s, summed over all attempts
    particle_steps_per_second REAL,
    summary_json              TEXT NOT NULL
) STRICT;

-- The decimated time series of a finished job.
CREATE TABLE samples (
    job_id          TEXT NOT NULL REFERENCES jobs (id),
    idx             INTEGER NOT NULL,
    time            REAL NOT NULL,   -- s
    intruder_x      REAL NOT NULL,   -- m
    drag            REAL NOT NULL,   -- N
    lift            REAL NOT NULL,   -- N
    z               REAL NOT NULL,
    rho             REAL NOT NULL,
    nonrattlers     INTEGER NOT NULL,
    rattlers        INTEGER NOT NULL,
    roi_z           REAL NOT NULL,
    roi_rho         REAL NOT NULL,
    roi_nonrattlers INTEGER NOT NULL,
    roi_rattlers    INTEGER NOT NULL,
    held_fraction   REAL NOT NULL,
    PRIMARY KEY (job_id, idx)
) STRICT, WITHOUT ROWID;

-- Exact engine states of running jobs (versioned, checksummed encoding).
CREATE TABLE checkpoints (
    job_id      TEXT NOT NULL REFERENCES jobs (id),
    step        INTEGER NOT NULL,
    created_at  TEXT NOT NULL,
    state       BLOB NOT NULL,
    PRIMARY KEY (job_id, step)
) STRICT;

-- Initial packings, built once per (scene, seed).
CREATE TABLE packings (
    scene_key   TEXT NOT NULL,
    seed        INTEGER NOT NULL,
    grains      INTEGER NOT NULL,
    data        BLOB NOT NULL,
    created_at  TEXT NOT NULL,
    PRIMARY KEY (scene_key, seed)
) STRICT;

-- One row per job of a campaign that finished (done), with its parameters
-- and results. v0 in m/s; v0_mm_s for convenience.
CREATE VIEW job_results AS
SELECT c.name AS campaign, j.id AS job_id, cj.role, cj.coefficient, cj.level, cj.grid_point,
       j.scene, j.grains, j.v0, j.v0 * 1000.0 AS v0_mm_s, j.travel, j.seed, j.dt, j.law,
       j.mu_gg, j.mu_gi, j.mu_gw, j.e_gg, j.e_gi, j.e_gw,
       j.mu_base_dyn_g, j.mu_base_stat_g, j.mu_base_dyn_i, j.v_threshold,
       r.drag_mean, r.drag_std, r.drag_min, r.drag_max, r.lift_mean,
       r.intruder_basal_friction, r.pull_mean,
       r.z_mean, r.rho_mean, r.nonrattlers_mean, r.rattlers_mean,
       r.roi_z_mean, r.roi_rho_mean, r.roi_nonrattlers_mean, r.roi_rattlers_mean,
       r.held_fraction_mean, r.samples, r.steps, r.dt_critical, r.dt_over_critical,
       r.wall_seconds, r.particle_steps_per_second
FROM campaign_jobs cj
JOIN campaigns c ON c.id = cj.campaign_id
JOIN jobs j ON j.id = cj.job_id
JOIN results r ON r.job_id = j.id
WHERE j.state = 'done';

-- <F> by campaign, role, coefficient level, velocity and numerics, over seeds:
-- mean, sample standard deviation and standard error of the per-seed means.
CREATE VIEW drag_by_level AS
SELECT campaign, role, coefficient, level, grid_point, v0, v0_mm_s, dt, law,
       COUNT(*) AS seeds,
       AVG(drag_mean) AS drag_mean,
       CASE WHEN COUNT(*) > 1 THEN
           sqrt(MAX(SUM(drag_mean * drag_mean) - COUNT(*) * AVG(drag_mean) * AVG(drag_mean), 0.0) / (COUNT(*) - 1))
       END AS drag_seed_std,
       CASE WHEN COUNT(*) > 1 THEN
           sqrt(MAX(SUM(drag_mean * drag_mean) - COUNT(*) * AVG(drag_mean) * AVG(drag_mean), 0.0) / (COUNT(*) - 1) / COUNT(*))
       END AS drag_sem,
       AVG(pull_mean) AS pull_mean,
       CASE WHEN COUNT(*) > 1 THEN
           sqrt(MAX(SUM(pull_mean * pull_mean) - COUNT(*) * AVG(pull_mean) * AVG(pull_mean), 0.0) / (COUNT(*) - 1) / COUNT(*))
       END AS pull_sem,
       AVG(drag_std) AS drag_fluctuation,
       AVG(z_mean) AS z_mean,
       AVG(rho_mean) AS rho_mean,
       AVG(nonrattlers_mean) AS nonrattlers_mean
FROM job_results
WHERE drag_mean IS NOT NULL
GROUP BY campaign, role, coefficient, level, grid_point, v0, dt, law;

-- One-at-a-time effects: each level's <F> against the base <F> at the same
-- velocity and numerics; relative_change = level / base - 1.
CREATE VIEW oat_effects AS
SELECT l.campaign, l.coefficient, l.level, l.v0, l.v0_mm_s, l.dt, l.law,
       l.seeds, l.drag_mean, l.drag_sem,
       b.drag_mean AS base_drag_mean, b.drag_sem AS base_drag_sem, b.seeds AS base_seeds,
       l.drag_mean / b.drag_mean - 1.0 AS relative_change
FROM drag_by_level l
JOIN drag_by_level b
  ON b.campaign = l.campaign AND b.role = 'base' AND b.v0 = l.v0 AND b.dt = l.dt AND b.law = l.law
WHERE l.role = 'one_at_a_time';
