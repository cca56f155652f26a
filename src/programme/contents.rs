//! What a programme holds once its report folders are read: the sites, the clearance
//! order of their zones, the pooled field recall, what was left out and why. Every
//! output (summary.json, GeoJSON, GeoPackage, the page) is made from it.

use crate::io::sites::site_folder::SiteFolder;
use crate::programme::density::PooledDensity;
use crate::programme::pool::{PooledRecall, SiteRecall};

/// One site as the programme shows it.
#[derive(Debug, Clone)]
pub struct Site {
    /// The report folder read.
    pub folder: SiteFolder,
    /// A name unique in the programme (the site's, with its folder when two share one).
    pub key: String,
    /// Link to its report.html, relative to the output folder.
    pub link: String,
    /// Its folder relative to the output folder.
    pub rel_dir: String,
}

/// Everything the outputs show.
#[derive(Debug, Clone)]
pub struct Programme {
    /// The sites, in the order read.
    pub sites: Vec<Site>,
    /// (site, zone index) in clearance order.
    pub order: Vec<(usize, usize)>,
    /// Field recall, per site with truth and pooled.
    pub recall: PooledRecall,
    /// Sites with truth, as indices into `sites` (the order of `recall.sites`).
    pub with_truth: Vec<usize>,
    /// The density of items pooled over the sites, when two or more record their
    /// zones' evidence.
    pub density: Option<PooledDensity>,
    /// Folders left out: the folder and why.
    pub excluded: Vec<(String, String)>,
    /// The warnings summary.json and the page record.
    pub warnings: Vec<String>,
    /// When the programme was made.
    pub generated: String,
}

impl Programme {
    /// Site `i`'s field recall, when it has truth items with a prediction.
    pub fn recall_of(&self, i: usize) -> Option<&SiteRecall> {
        let k = self.with_truth.iter().position(|&k| k == i)?;
        self.recall.sites[k].as_ref()
    }
}
