-- grainsweep store, version 2. Applied once, in one transaction, on top of
-- version 1; never edited after release.
--
-- - The views use only the core SQL of every SQLite >= 3.37 (no sqrt or other
--   math functions): spreads over seeds are given as variances [N^2]; the
--   standard error is the square root of *_sem_sq, taken by the client
--   (grainsweep's report does; in a SQLite built with its math functions,
--   sqrt(drag_sem_sq)).
-- - results.samples (the ROI steps averaged) is renamed roi_steps, apart from
--   the samples table (the stored series).
-- - campaign_jobs.coefficient is NULL, like level, on base and grid rows.
-- - The table `columns` gives the unit and meaning of every column of every
--   table and view.

DROP VIEW oat_effects;
DROP VIEW drag_by_level;
DROP VIEW job_results;

ALTER TABLE results RENAME COLUMN samples TO roi_steps;

-- Which jobs a campaign holds and why: the base point, a one-at-a-time level
-- of one coefficient, or a point of a grid (grid_point: JSON of its values).
CREATE TABLE campaign_jobs_v2 (
    campaign_id  INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
    job_id       TEXT NOT NULL REFERENCES jobs (id),
    role         TEXT NOT NULL CHECK (role IN ('base', 'one_at_a_time', 'grid')),
    coefficient  TEXT,                       -- the coefficient varied (one_at_a_time), else NULL
    level        REAL,                       -- its value (one_at_a_time), else NULL
    grid_point   TEXT NOT NULL DEFAULT '',   -- JSON of the point (grid), else ''
    CHECK ((role = 'one_at_a_time') = (coefficient IS NOT NULL AND level IS NOT NULL)),
    CHECK ((role = 'grid') = (grid_point != '')),
    CHECK (coefficient != '')
) STRICT;

INSERT INTO campaign_jobs_v2 (campaign_id, job_id, role, coefficient, level, grid_point)
SELECT campaign_id, job_id, role,
       CASE WHEN role = 'one_at_a_time' THEN coefficient END,
       CASE WHEN role = 'one_at_a_time' THEN level END,
       grid_point
FROM campaign_jobs;

DROP TABLE campaign_jobs;
ALTER TABLE campaign_jobs_v2 RENAME TO campaign_jobs;

-- One membership per (campaign, job, role, coefficient, grid point); NULL
-- coefficients compare equal here.
CREATE UNIQUE INDEX campaign_jobs_member
    ON campaign_jobs (campaign_id, job_id, role, coalesce(coefficient, ''), grid_point);
CREATE INDEX campaign_jobs_job ON campaign_jobs (job_id);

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
       r.held_fraction_mean, r.roi_steps, r.steps, r.dt_critical, r.dt_over_critical,
       r.wall_seconds, r.particle_steps_per_second
FROM campaign_jobs cj
JOIN campaigns c ON c.id = cj.campaign_id
JOIN jobs j ON j.id = cj.job_id
JOIN results r ON r.job_id = j.id
WHERE j.state = 'done';

-- <F> by campaign, role, coefficient level, velocity and numerics, over seeds:
-- the mean, the sample variance of the per-seed means and the squared
-- standard error (variance / seeds), both in N^2 and NULL with one seed.
CREATE VIEW drag_by_level AS
SELECT campaign, role, coefficient, level, grid_point, v0, v0_mm_s, dt, law,
       COUNT(*) AS seeds,
       AVG(drag_mean) AS drag_mean,
       CASE WHEN COUNT(*) > 1 THEN
           MAX(SUM(drag_mean * drag_mean) - COUNT(*) * AVG(drag_mean) * AVG(drag_mean), 0.0) / (COUNT(*) - 1)
       END AS drag_seed_var,
       CASE WHEN COUNT(*) > 1 THEN
           MAX(SUM(drag_mean * drag_mean) - COUNT(*) * AVG(drag_mean) * AVG(drag_mean), 0.0) / (COUNT(*) - 1) / COUNT(*)
       END AS drag_sem_sq,
       AVG(pull_mean) AS pull_mean,
       CASE WHEN COUNT(*) > 1 THEN
           MAX(SUM(pull_mean * pull_mean) - COUNT(*) * AVG(pull_mean) * AVG(pull_mean), 0.0) / (COUNT(*) - 1) / COUNT(*)
       END AS pull_sem_sq,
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
       l.seeds, l.drag_mean, l.drag_sem_sq,
       b.drag_mean AS base_drag_mean, b.drag_sem_sq AS base_drag_sem_sq, b.seeds AS base_seeds,
       l.drag_mean / b.drag_mean - 1.0 AS relative_change
FROM drag_by_level l
JOIN drag_by_level b
  ON b.campaign = l.campaign AND b.role = 'base' AND b.v0 = l.v0 AND b.dt = l.dt AND b.law = l.law
WHERE l.role = 'one_at_a_time';

-- The unit and meaning of every column of every table and view: unit '-' for
-- a dimensionless number, NULL for what is not a quantity (ids, names, text).
CREATE TABLE columns (
    relation  TEXT NOT NULL,   -- table or view
    name      TEXT NOT NULL,   -- column
    unit      TEXT,
    meaning   TEXT NOT NULL,
    PRIMARY KEY (relation, name)
) STRICT;

INSERT INTO columns (relation, name, unit, meaning) VALUES
    ('campaigns', 'id', NULL, 'row id of the campaign'),
    ('campaigns', 'name', NULL, 'the name of the spec'),
    ('campaigns', 'spec_json', NULL, 'the spec as last run, canonical JSON'),
    ('campaigns', 'created_at', NULL, 'UTC time of the first run, ISO 8601'),
    ('campaigns', 'updated_at', NULL, 'UTC time of the last run, ISO 8601'),

    ('jobs', 'id', NULL, 'hash of the resolved configuration and the model version'),
    ('jobs', 'model_version', NULL, 'the engine model version the job was defined with'),
    ('jobs', 'config_json', NULL, 'the engine configuration (SimConfig), canonical JSON, SI units'),
    ('jobs', 'scene', NULL, 'scene label: small, paper or custom'),
    ('jobs', 'grains', '-', 'number of grains'),
    ('jobs', 'v0', 'm/s', 'intruder speed V0'),
    ('jobs', 'travel', 'm', 'travel of the intruder'),
    ('jobs', 'seed', '-', 'seed of the initial packing'),
    ('jobs', 'dt', 's', 'time step'),
    ('jobs', 'law', NULL, 'contact law: cylinder, hooke or hertz'),
    ('jobs', 'mu_gg', '-', 'Coulomb friction grain-grain'),
    ('jobs', 'mu_gi', '-', 'Coulomb friction grain-intruder'),
    ('jobs', 'mu_gw', '-', 'Coulomb friction grain-wall'),
    ('jobs', 'e_gg', '-', 'normal restitution grain-grain'),
    ('jobs', 'e_gi', '-', 'normal restitution grain-intruder'),
    ('jobs', 'e_gw', '-', 'normal restitution grain-wall'),
    ('jobs', 'mu_base_dyn_g', '-', 'dynamic plate friction of a grain'),
    ('jobs', 'mu_base_stat_g', '-', 'static plate friction of a grain'),
    ('jobs', 'mu_base_dyn_i', '-', 'dynamic plate friction of the intruder'),
    ('jobs', 'v_threshold', 'm/s', 'speed below which a grain is held by static plate friction'),
    ('jobs', 'total_steps', '-', 'time steps of the whole travel'),
    ('jobs', 'state', NULL, 'pending, running, interrupted, done, failed or unstable'),
    ('jobs', 'lease_owner', NULL, 'host:pid:nonce of the process running the job'),
    ('jobs', 'lease_expires_at', 'unix s', 'when the lease ends without a heartbeat'),
    ('jobs', 'progress_step', '-', 'steps done at the last heartbeat or checkpoint'),
    ('jobs', 'attempts', '-', 'times a run took the job'),
    ('jobs', 'error', NULL, 'why a failed or unstable job ended'),
    ('jobs', 'created_at', NULL, 'UTC time the job was defined, ISO 8601'),
    ('jobs', 'started_at', NULL, 'UTC time of the first start, ISO 8601'),
    ('jobs', 'finished_at', NULL, 'UTC time it ended, ISO 8601'),

    ('campaign_jobs', 'campaign_id', NULL, 'the campaign (campaigns.id)'),
    ('campaign_jobs', 'job_id', NULL, 'the job (jobs.id)'),
    ('campaign_jobs', 'role', NULL, 'base, one_at_a_time or grid'),
    ('campaign_jobs', 'coefficient', NULL, 'the coefficient varied (one_at_a_time), else NULL'),
    ('campaign_jobs', 'level', 'coefficient unit', 'its value (one_at_a_time), else NULL; m/s for v_threshold, else -'),
    ('campaign_jobs', 'grid_point', NULL, 'JSON of the coefficient values of a grid point, else empty'),

    ('results', 'job_id', NULL, 'the job (jobs.id)'),
    ('results', 'drag_mean', 'N', 'mean drag on the intruder from the grains while it is in the ROI, <F>'),
    ('results', 'drag_std', 'N', 'standard deviation in time of the drag in the ROI'),
    ('results', 'drag_min', 'N', 'smallest drag in the ROI'),
    ('results', 'drag_max', 'N', 'largest drag in the ROI'),
    ('results', 'lift_mean', 'N', 'mean transverse force from the grains in the ROI'),
    ('results', 'intruder_basal_friction', 'N', 'plate friction on the intruder'),
    ('results', 'pull_mean', 'N', 'mean pulling force: drag plus the intruder''s plate friction'),
    ('results', 'z_mean', '-', 'mean contact number Z of the cell over the ROI passage'),
    ('results', 'rho_mean', '-', 'mean fabric anisotropy rho of the cell over the ROI passage'),
    ('results', 'nonrattlers_mean', '-', 'mean number of non-rattlers of the cell'),
    ('results', 'rattlers_mean', '-', 'mean number of rattlers of the cell'),
    ('results', 'roi_z_mean', '-', 'mean contact number inside the ROI'),
    ('results', 'roi_rho_mean', '-', 'mean fabric anisotropy inside the ROI'),
    ('results', 'roi_nonrattlers_mean', '-', 'mean number of non-rattlers inside the ROI'),
    ('results', 'roi_rattlers_mean', '-', 'mean number of rattlers inside the ROI'),
    ('results', 'held_fraction_mean', '-', 'mean fraction of grains held by static plate friction'),
    ('results', 'roi_steps', '-', 'time steps averaged in the ROI means'),
    ('results', 'series_samples', '-', 'rows of the stored series (samples table)'),
    ('results', 'steps', '-', 'time steps simulated'),
    ('results', 'dt_critical', 's', 'critical time step of the stiffest contact'),
    ('results', 'dt_over_critical', '-', 'dt / dt_critical'),
    ('results', 'dt_rayleigh', 's', 'Rayleigh time of the smallest grain'),
    ('results', 'neighbor_rebuilds', '-', 'rebuilds of the neighbour list'),
    ('results', 'wall_seconds', 's', 'wall time of the job, summed over its attempts'),
    ('results', 'particle_steps_per_second', '1/s', 'grains times steps over wall time'),
    ('results', 'summary_json', NULL, 'every figure of `grainsweep sim --json`'),

    ('samples', 'job_id', NULL, 'the job (jobs.id)'),
    ('samples', 'idx', '-', 'index of the sample in time order'),
    ('samples', 'time', 's', 'simulated time'),
    ('samples', 'intruder_x', 'm', 'intruder centre x (0 at the cell centre)'),
    ('samples', 'drag', 'N', 'drag from the grains'),
    ('samples', 'lift', 'N', 'transverse force from the grains'),
    ('samples', 'z', '-', 'contact number Z of the cell'),
    ('samples', 'rho', '-', 'fabric anisotropy rho of the cell'),
    ('samples', 'nonrattlers', '-', 'non-rattlers of the cell'),
    ('samples', 'rattlers', '-', 'rattlers of the cell'),
    ('samples', 'roi_z', '-', 'contact number inside the ROI'),
    ('samples', 'roi_rho', '-', 'fabric anisotropy inside the ROI'),
    ('samples', 'roi_nonrattlers', '-', 'non-rattlers inside the ROI'),
    ('samples', 'roi_rattlers', '-', 'rattlers inside the ROI'),
    ('samples', 'held_fraction', '-', 'fraction of grains held by static plate friction'),

    ('checkpoints', 'job_id', NULL, 'the job (jobs.id)'),
    ('checkpoints', 'step', '-', 'the step of the saved state'),
    ('checkpoints', 'created_at', NULL, 'UTC time, ISO 8601'),
    ('checkpoints', 'state', NULL, 'exact engine state, versioned and checksummed binary'),

    ('packings', 'scene_key', NULL, 'hash of the scene'),
    ('packings', 'seed', '-', 'seed of the packing'),
    ('packings', 'grains', '-', 'number of grains'),
    ('packings', 'data', NULL, 'the packed positions, binary'),
    ('packings', 'created_at', NULL, 'UTC time, ISO 8601'),

    ('columns', 'relation', NULL, 'table or view'),
    ('columns', 'name', NULL, 'column'),
    ('columns', 'unit', NULL, 'unit of the values; - for dimensionless, NULL for what is not a quantity'),
    ('columns', 'meaning', NULL, 'what the column holds'),

    ('job_results', 'campaign', NULL, 'campaign name'),
    ('job_results', 'job_id', NULL, 'the job'),
    ('job_results', 'role', NULL, 'base, one_at_a_time or grid'),
    ('job_results', 'coefficient', NULL, 'the coefficient varied (one_at_a_time), else NULL'),
    ('job_results', 'level', 'coefficient unit', 'its value (one_at_a_time), else NULL'),
    ('job_results', 'grid_point', NULL, 'JSON of a grid point, else empty'),
    ('job_results', 'scene', NULL, 'scene label'),
    ('job_results', 'grains', '-', 'number of grains'),
    ('job_results', 'v0', 'm/s', 'intruder speed V0'),
    ('job_results', 'v0_mm_s', 'mm/s', 'intruder speed V0'),
    ('job_results', 'travel', 'm', 'travel of the intruder'),
    ('job_results', 'seed', '-', 'seed of the initial packing'),
    ('job_results', 'dt', 's', 'time step'),
    ('job_results', 'law', NULL, 'contact law'),
    ('job_results', 'mu_gg', '-', 'Coulomb friction grain-grain'),
    ('job_results', 'mu_gi', '-', 'Coulomb friction grain-intruder'),
    ('job_results', 'mu_gw', '-', 'Coulomb friction grain-wall'),
    ('job_results', 'e_gg', '-', 'normal restitution grain-grain'),
    ('job_results', 'e_gi', '-', 'normal restitution grain-intruder'),
    ('job_results', 'e_gw', '-', 'normal restitution grain-wall'),
    ('job_results', 'mu_base_dyn_g', '-', 'dynamic plate friction of a grain'),
    ('job_results', 'mu_base_stat_g', '-', 'static plate friction of a grain'),
    ('job_results', 'mu_base_dyn_i', '-', 'dynamic plate friction of the intruder'),
    ('job_results', 'v_threshold', 'm/s', 'speed below which a grain is held by static plate friction'),
    ('job_results', 'drag_mean', 'N', 'mean drag in the ROI, <F>'),
    ('job_results', 'drag_std', 'N', 'standard deviation in time of the drag in the ROI'),
    ('job_results', 'drag_min', 'N', 'smallest drag in the ROI'),
    ('job_results', 'drag_max', 'N', 'largest drag in the ROI'),
    ('job_results', 'lift_mean', 'N', 'mean transverse force in the ROI'),
    ('job_results', 'intruder_basal_friction', 'N', 'plate friction on the intruder'),
    ('job_results', 'pull_mean', 'N', 'mean pulling force: drag plus plate friction'),
    ('job_results', 'z_mean', '-', 'mean contact number of the cell'),
    ('job_results', 'rho_mean', '-', 'mean fabric anisotropy of the cell'),
    ('job_results', 'nonrattlers_mean', '-', 'mean number of non-rattlers of the cell'),
    ('job_results', 'rattlers_mean', '-', 'mean number of rattlers of the cell'),
    ('job_results', 'roi_z_mean', '-', 'mean contact number inside the ROI'),
    ('job_results', 'roi_rho_mean', '-', 'mean fabric anisotropy inside the ROI'),
    ('job_results', 'roi_nonrattlers_mean', '-', 'mean number of non-rattlers inside the ROI'),
    ('job_results', 'roi_rattlers_mean', '-', 'mean number of rattlers inside the ROI'),
    ('job_results', 'held_fraction_mean', '-', 'mean fraction of grains held by the plate'),
    ('job_results', 'roi_steps', '-', 'time steps averaged in the ROI means'),
    ('job_results', 'steps', '-', 'time steps simulated'),
    ('job_results', 'dt_critical', 's', 'critical time step'),
    ('job_results', 'dt_over_critical', '-', 'dt / dt_critical'),
    ('job_results', 'wall_seconds', 's', 'wall time of the job'),
    ('job_results', 'particle_steps_per_second', '1/s', 'grains times steps over wall time'),

    ('drag_by_level', 'campaign', NULL, 'campaign name'),
    ('drag_by_level', 'role', NULL, 'base, one_at_a_time or grid'),
    ('drag_by_level', 'coefficient', NULL, 'the coefficient varied (one_at_a_time), else NULL'),
    ('drag_by_level', 'level', 'coefficient unit', 'its value (one_at_a_time), else NULL'),
    ('drag_by_level', 'grid_point', NULL, 'JSON of a grid point, else empty'),
    ('drag_by_level', 'v0', 'm/s', 'intruder speed V0'),
    ('drag_by_level', 'v0_mm_s', 'mm/s', 'intruder speed V0'),
    ('drag_by_level', 'dt', 's', 'time step'),
    ('drag_by_level', 'law', NULL, 'contact law'),
    ('drag_by_level', 'seeds', '-', 'finished seeds with a drag'),
    ('drag_by_level', 'drag_mean', 'N', 'mean over seeds of <F>'),
    ('drag_by_level', 'drag_seed_var', 'N^2', 'sample variance over seeds of <F> (NULL with one seed); its root is the spread over seeds'),
    ('drag_by_level', 'drag_sem_sq', 'N^2', 'squared standard error of drag_mean, drag_seed_var / seeds; its root is the SEM'),
    ('drag_by_level', 'pull_mean', 'N', 'mean over seeds of the pulling force'),
    ('drag_by_level', 'pull_sem_sq', 'N^2', 'squared standard error of pull_mean; its root is the SEM'),
    ('drag_by_level', 'drag_fluctuation', 'N', 'mean over seeds of the drag''s standard deviation in time'),
    ('drag_by_level', 'z_mean', '-', 'mean over seeds of the contact number of the cell'),
    ('drag_by_level', 'rho_mean', '-', 'mean over seeds of the fabric anisotropy of the cell'),
    ('drag_by_level', 'nonrattlers_mean', '-', 'mean over seeds of the number of non-rattlers'),

    ('oat_effects', 'campaign', NULL, 'campaign name'),
    ('oat_effects', 'coefficient', NULL, 'the coefficient varied'),
    ('oat_effects', 'level', 'coefficient unit', 'its value; m/s for v_threshold, else -'),
    ('oat_effects', 'v0', 'm/s', 'intruder speed V0'),
    ('oat_effects', 'v0_mm_s', 'mm/s', 'intruder speed V0'),
    ('oat_effects', 'dt', 's', 'time step'),
    ('oat_effects', 'law', NULL, 'contact law'),
    ('oat_effects', 'seeds', '-', 'finished seeds of the level'),
    ('oat_effects', 'drag_mean', 'N', '<F> of the level, mean over seeds'),
    ('oat_effects', 'drag_sem_sq', 'N^2', 'squared standard error of drag_mean'),
    ('oat_effects', 'base_drag_mean', 'N', '<F> of the base at the same V0 and numerics'),
    ('oat_effects', 'base_drag_sem_sq', 'N^2', 'squared standard error of base_drag_mean'),
    ('oat_effects', 'base_seeds', '-', 'finished seeds of the base'),
    ('oat_effects', 'relative_change', '-', 'drag_mean / base_drag_mean - 1');
