//! The programme page (`index.html`): one self-contained page over many sites, built
//! from figures already computed ([`crate::programme`]); the template is
//! `templates/programme.html`, and askama escapes every value not marked `safe`.

use askama::Template;

/// One site row, formatted.
#[derive(Debug, Clone, Default)]
pub struct SiteRow {
    /// Position in the table (the map's labels).
    pub number: String,
    /// Site name.
    pub name: String,
    /// Link to the site's report.html, relative to the page.
    pub link: String,
    /// When the report was written.
    pub created: String,
    /// Zones.
    pub zones: String,
    /// Area, ha.
    pub area_ha: String,
    /// Detections counted.
    pub found: String,
    /// Mean detectability.
    pub detectability: String,
    /// Expected items remaining.
    pub remaining: String,
    /// Rank of its most urgent zone in the programme.
    pub top_zone_rank: String,
    /// Field recall (observed / predicted), or an em dash without truth.
    pub recall: String,
    /// Whether field recall is below the prediction.
    pub recall_low: bool,
    /// The detector.
    pub detector: String,
    /// The report's warnings.
    pub warnings: String,
}

/// One zone row of the programme ranking, formatted.
#[derive(Debug, Clone, Default)]
pub struct ZoneRow {
    /// Programme rank, 1 = clear first.
    pub rank: String,
    /// Site name.
    pub site: String,
    /// Link to the site's report.
    pub link: String,
    /// Zone name.
    pub zone: String,
    /// Area, ha.
    pub area_ha: String,
    /// Found.
    pub found: String,
    /// Mean detectability.
    pub detectability: String,
    /// Share imaged.
    pub imaged: String,
    /// Expected remaining items per ha.
    pub remaining_per_ha: String,
    /// 95 % interval per ha.
    pub interval_per_ha: String,
    /// CSS colour of the remaining figure.
    pub colour: String,
    /// Which estimate.
    pub estimator: String,
}

/// One site's field recall row.
#[derive(Debug, Clone, Default)]
pub struct RecallRow {
    /// Site name.
    pub site: String,
    /// Truth items.
    pub items: String,
    /// Found.
    pub found: String,
    /// Observed recall with its Wilson 95 % interval.
    pub observed: String,
    /// Mean predicted.
    pub predicted: String,
    /// A plain-word verdict.
    pub verdict: String,
    /// Whether the map promised more than the detector delivered.
    pub low: bool,
}

/// The whole page.
#[derive(Template, Debug, Clone, Default)]
#[template(path = "programme.html")]
pub struct ProgrammePage {
    /// Programme name.
    pub title: String,
    /// Tool version.
    pub version: String,
    /// Generation time.
    pub generated: String,
    /// One-paragraph summary.
    pub lead: String,
    /// Headline figures (value, label).
    pub cards: Vec<(String, String)>,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Sites.
    pub sites: Vec<SiteRow>,
    /// The overview map (built with escaping).
    pub map_svg: String,
    /// The cards its sites and zones link to, one shown at a time by `:target`: (id,
    /// text, link to the site's report).
    pub map_cards: Vec<(String, String, String)>,
    /// The colour key, (colour, label).
    pub key: Vec<(String, String)>,
    /// Zones in clearance order (the most urgent, as many as `--zones-listed` asks).
    pub zones: Vec<ZoneRow>,
    /// A sentence when not every zone is listed.
    pub zones_note: String,
    /// How the ranking is made.
    pub ranking_note: String,
    /// Pooled field recall: a sentence, the plot and the per-site rows.
    pub recall_lead: String,
    /// Observed vs predicted plot over every site's truth.
    pub recall_svg: String,
    /// Per-site recall rows.
    pub recall_rows: Vec<RecallRow>,
    /// The density of items pooled over the sites, a sentence (empty: none pooled).
    pub density_note: String,
    /// The report options that give it to a site.
    pub density_options: String,
    /// Sites left out, with why.
    pub excluded: Vec<(String, String)>,
    /// Provenance: site, manifest path, manifest SHA-256.
    pub manifests: Vec<(String, String, String)>,
}
