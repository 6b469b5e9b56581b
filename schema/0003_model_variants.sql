-- grainsweep store, version 3. Applied once, in one transaction, on top of
-- version 2; never edited after release.
--
-- Model variants (docs/model.md, "Variants"): a campaign may hold a job as a
-- variant of the model, role 'variant', with coefficient = 'model.KEY' (the
-- option varied), level NULL and grid_point = the option's name. SQLite
-- cannot change a CHECK constraint in place, so campaign_jobs is rebuilt
-- with the same columns, rows and indexes. legacy_alter_table keeps the
-- views that read campaign_jobs as they are (they name the table, which
-- exists again after the rename).
PRAGMA legacy_alter_table = ON;

CREATE TABLE campaign_jobs_v3 (
    campaign_id  INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
    job_id       TEXT NOT NULL REFERENCES jobs (id),
    role         TEXT NOT NULL CHECK (role IN ('base', 'one_at_a_time', 'grid', 'variant')),
    coefficient  TEXT,                       -- the coefficient varied (one_at_a_time), 'model.KEY' (variant), else NULL
    level        REAL,                       -- its value (one_at_a_time), else NULL
    grid_point   TEXT NOT NULL DEFAULT '',   -- JSON of the point (grid), the option's name (variant), else ''
    CHECK (CASE role
        WHEN 'base' THEN coefficient IS NULL AND level IS NULL AND grid_point = ''
        WHEN 'one_at_a_time' THEN coefficient IS NOT NULL AND coefficient != '' AND level IS NOT NULL AND grid_point = ''
        WHEN 'grid' THEN coefficient IS NULL AND level IS NULL AND grid_point != ''
        WHEN 'variant' THEN coefficient LIKE 'model.%' AND level IS NULL AND grid_point != ''
    END)
) STRICT;

INSERT INTO campaign_jobs_v3 (campaign_id, job_id, role, coefficient, level, grid_point)
SELECT campaign_id, job_id, role, coefficient, level, grid_point FROM campaign_jobs;

DROP TABLE campaign_jobs;
ALTER TABLE campaign_jobs_v3 RENAME TO campaign_jobs;

CREATE UNIQUE INDEX campaign_jobs_member
    ON campaign_jobs (campaign_id, job_id, role, coalesce(coefficient, ''), grid_point);
CREATE INDEX campaign_jobs_job ON campaign_jobs (job_id);

PRAGMA legacy_alter_table = OFF;

UPDATE columns SET meaning = 'base, one_at_a_time, grid or variant'
WHERE name = 'role' AND relation IN ('campaign_jobs', 'job_results', 'drag_by_level');
UPDATE columns SET meaning = 'the coefficient varied (one_at_a_time), model.KEY (variant: the model option varied), else NULL'
WHERE name = 'coefficient' AND relation IN ('campaign_jobs', 'job_results', 'drag_by_level');
UPDATE columns SET meaning = 'JSON of the coefficient values of a grid point, the option''s name (variant), else empty'
WHERE name = 'grid_point' AND relation IN ('campaign_jobs', 'job_results', 'drag_by_level');
