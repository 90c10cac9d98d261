//! etna-calibrate: calibration of the body-slip model (4.2) by IPEM
//! (§4.1.2–4.1.3) from drives whose start and end poses were measured.
//!
//! - [`campaign`] / [`campaign_run`]: a campaign file and its drives on the
//!   simulator (one MCAP per drive, `endpoints.csv`);
//! - [`drive_recording`] / [`drives`]: what a recorded drive gives IPEM
//!   (simulated or field data, the same channels);
//! - [`endpoints`]: the measured endpoints (CSV);
//! - [`report`]: `fit` and `validate`, parameter files, the plots of Fig. 4.2;
//! - [`generator`]: the 19-drive campaign of Fig. 4.2 on a terrain.

pub mod campaign;
pub mod campaign_run;
pub mod drive_recording;
pub mod drives;
pub mod endpoints;
pub mod generator;
pub mod report;
