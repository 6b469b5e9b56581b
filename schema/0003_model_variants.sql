-- Model variants (docs/model.md, "Variants"): a campaign may hold a job as a
-- variant of the model, role 'variant', with coefficient = 'model.KEY' (the
-- option varied) and grid_point = the option's name. SQLite cannot change a
-- CHECK constraint in place, so campaign_jobs is rebuilt with the same
-- columns, rows and index. legacy_alter_table keeps the views that read
-- campaign_jobs as they are (they name the table, which exists again after
-- the rename), whatever earlier migrations made of them.
PRAGMA legacy_alter_table = ON;

CREATE TABLE campaign_jobs_variants (
    campaign_id  INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
    job_id       TEXT NOT NULL REFERENCES jobs (id),
    role         TEXT NOT NULL CHECK (role IN ('base', 'one_at_a_time', 'grid', 'variant')),
    coefficient  TEXT NOT NULL DEFAULT '',   -- the coefficient varied (one_at_a_time), 'model.KEY' (variant)
    level        REAL,                       -- its value (one_at_a_time)
    grid_point   TEXT NOT NULL DEFAULT '',   -- JSON of the grid point (grid), the option's name (variant)
    PRIMARY KEY (campaign_id, job_id, role, coefficient, grid_point)
) STRICT;

INSERT INTO campaign_jobs_variants (campaign_id, job_id, role, coefficient, level, grid_point)
SELECT campaign_id, job_id, role, coefficient, level, grid_point FROM campaign_jobs;

DROP TABLE campaign_jobs;
ALTER TABLE campaign_jobs_variants RENAME TO campaign_jobs;
CREATE INDEX campaign_jobs_job ON campaign_jobs (job_id);

PRAGMA legacy_alter_table = OFF;
