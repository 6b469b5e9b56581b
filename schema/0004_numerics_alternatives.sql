-- grainsweep store, version 4. Applied once, in one transaction, on top of
-- version 3; never edited after release.
--
-- Numerics alternatives (docs/model.md, "Speed against accuracy"): a
-- campaign may hold a job as a named alternative of its numerics, role
-- 'alternative', with coefficient = 'alternative.KIND' (dt, law, sleep,
-- stiffness, inertia, cell or other), level NULL and grid_point = the
-- alternative's name. campaign_jobs is rebuilt as in version 3 to widen its
-- CHECK. A job whose numerics `auto` chose records the choice and its
-- evidence in jobs.numerics_choice.
PRAGMA legacy_alter_table = ON;

CREATE TABLE campaign_jobs_v4 (
    campaign_id  INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
    job_id       TEXT NOT NULL REFERENCES jobs (id),
    role         TEXT NOT NULL CHECK (role IN ('base', 'one_at_a_time', 'grid', 'variant', 'alternative')),
    coefficient  TEXT,                       -- the coefficient varied (one_at_a_time), 'model.KEY' (variant), 'alternative.KIND' (alternative), else NULL
    level        REAL,                       -- its value (one_at_a_time), else NULL
    grid_point   TEXT NOT NULL DEFAULT '',   -- JSON of the point (grid), the option's name (variant), the alternative's name, else ''
    CHECK (CASE role
        WHEN 'base' THEN coefficient IS NULL AND level IS NULL AND grid_point = ''
        WHEN 'one_at_a_time' THEN coefficient IS NOT NULL AND coefficient != '' AND level IS NOT NULL AND grid_point = ''
        WHEN 'grid' THEN coefficient IS NULL AND level IS NULL AND grid_point != ''
        WHEN 'variant' THEN coefficient LIKE 'model.%' AND level IS NULL AND grid_point != ''
        WHEN 'alternative' THEN coefficient LIKE 'alternative.%' AND level IS NULL AND grid_point != ''
    END)
) STRICT;

INSERT INTO campaign_jobs_v4 (campaign_id, job_id, role, coefficient, level, grid_point)
SELECT campaign_id, job_id, role, coefficient, level, grid_point FROM campaign_jobs;

DROP TABLE campaign_jobs;
ALTER TABLE campaign_jobs_v4 RENAME TO campaign_jobs;

CREATE UNIQUE INDEX campaign_jobs_member
    ON campaign_jobs (campaign_id, job_id, role, coalesce(coefficient, ''), grid_point);
CREATE INDEX campaign_jobs_job ON campaign_jobs (job_id);

PRAGMA legacy_alter_table = OFF;

ALTER TABLE jobs ADD COLUMN numerics_choice TEXT NOT NULL DEFAULT '';

UPDATE columns SET meaning = 'base, one_at_a_time, grid, variant or alternative'
WHERE name = 'role' AND relation IN ('campaign_jobs', 'job_results', 'drag_by_level');
UPDATE columns SET meaning = 'the coefficient varied (one_at_a_time), model.KEY (variant: the model option varied), alternative.KIND (alternative: dt, law, sleep, stiffness, inertia, cell or other), else NULL'
WHERE name = 'coefficient' AND relation IN ('campaign_jobs', 'job_results', 'drag_by_level');
UPDATE columns SET meaning = 'JSON of the coefficient values of a grid point, the option''s name (variant), the alternative''s name (alternative), else empty'
WHERE name = 'grid_point' AND relation IN ('campaign_jobs', 'job_results', 'drag_by_level');
INSERT INTO columns (relation, name, unit, meaning) VALUES
    ('jobs', 'numerics_choice', NULL, 'JSON of the choice of numerics "auto" made (tolerance, reading, the alternative chosen and its measured error), else empty');
