//! The HTML evidence report: one self-contained page (inline CSS and SVG, the raster as
//! a `data:` PNG, a Content-Security-Policy that forbids any request). The template is
//! `templates/report.html`; askama escapes every value not marked `safe`, and the SVG
//! marked safe is built with [`super::svg::esc`] on every user string.

use askama::Template;

/// One row of the zone table, formatted.
#[derive(Debug, Clone, Default)]
pub struct ZoneRow {
    /// Priority rank (1 = clear first; — for the site and the ground outside zones).
    pub rank: String,
    /// The row's anchor, which the map's badges link to (empty: not a ranked zone).
    pub anchor: String,
    /// Why the zone stands where it does, in one line.
    pub why: String,
    /// Zone name.
    pub name: String,
    /// Area, m².
    pub area: String,
    /// Share of the area imaged with a valid detectability.
    pub imaged: String,
    /// Found count.
    pub found: String,
    /// The mean detectability the figures use (calibrated, or the map's).
    pub detectability: String,
    /// The map's mean detectability (diagnostic).
    pub map_detectability: String,
    /// CSS colour of the detectability the figures use.
    pub colour: String,
    /// Expected remaining (the headline), or "not imaged".
    pub remaining: String,
    /// Its 95 % interval.
    pub interval: String,
    /// P(at least one remains).
    pub p_any: String,
    /// Expected remaining per hectare.
    pub remaining_per_ha: String,
    /// Diagnostic: expected total, per area (n / D̄).
    pub per_area: String,
    /// Diagnostic: n / D̄ − n.
    pub undetected: String,
    /// Diagnostic: Horvitz–Thompson total ± SE.
    pub ht: String,
    /// Diagnostic: the map's 95 % upper bound on the number present.
    pub upper: String,
    /// Diagnostic: P(one present item was missed), 1 − D̄.
    pub p_miss: String,
    /// Found per hectare.
    pub density: String,
    /// Hv mean / p95 in cm.
    pub hv: String,
    /// Fcover mean.
    pub fcover: String,
    /// Detectability p05–p95.
    pub det_range: String,
    /// Diagnostic: the calibrated total found ÷ calibrated detectability.
    pub cal_total: String,
}

/// The QA section, formatted.
#[derive(Debug, Clone, Default)]
pub struct QaView {
    /// One sentence.
    pub lead: String,
    /// Per class: class, items, TP, FN, FP, recall, precision.
    pub classes: Vec<(String, String, String, String, String, String, String)>,
    /// Headline figures (value, label).
    pub cards: Vec<(String, String)>,
    /// Observed vs predicted plot.
    pub rolling_svg: String,
    /// Recall vs cover plot.
    pub cover_svg: String,
    /// Reliability rows: bin, items, mean predicted, observed, Wilson interval.
    pub reliability: Vec<(String, String, String, String, String)>,
}

/// The whole page.
#[derive(Template, Debug, Clone, Default)]
#[template(path = "report.html")]
pub struct ReportPage {
    /// Site name.
    pub site: String,
    /// Tool version.
    pub version: String,
    /// Generation time (UTC, RFC 3339).
    pub generated: String,
    /// The class whose detectability the map and headline use.
    pub reference_class: String,
    /// Cell size, e.g. `0.5 m`.
    pub cell: String,
    /// One-paragraph summary.
    pub lead: String,
    /// Headline figures (value, label).
    pub cards: Vec<(String, String)>,
    /// Warnings for the reader.
    pub warnings: Vec<String>,
    /// The map (built with escaping).
    pub map_svg: String,
    /// The tables of the map's markers' details, one row shown at a time by `:target`
    /// (built with escaping).
    pub map_marks: String,
    /// Whether an orthomosaic lies under the map (the page then offers a layer control).
    pub has_ortho: bool,
    /// What lies under the map; what its ticks, north arrow and scale bar mean.
    pub map_caption: String,
    /// The colour legend.
    pub legend_svg: String,
    /// The colour ramp's name (viridis), which the legend states.
    pub ramp_name: String,
    /// Which detectability colours the map: `calibrated` or `map`.
    pub map_colour: String,
    /// Whether truth markers are drawn.
    pub has_truth: bool,
    /// How zones are ranked.
    pub ranking_note: String,
    /// Whether the figures come through a field calibration.
    pub calibrated: bool,
    /// Whether that calibration is the team's own (fitted on its QA sites).
    pub own_calibration: bool,
    /// On top of the page: what the figures assume, and the evidence against that.
    pub trust_note: String,
    /// Zone rows in priority order.
    pub zones: Vec<ZoneRow>,
    /// The ground outside every zone, when there is some.
    pub outside: Option<ZoneRow>,
    /// The whole site: the sum of the zones and the ground outside them.
    pub total: Option<ZoneRow>,
    /// QA, when truth was given.
    pub qa: Option<QaView>,
    /// Provenance (key, value).
    pub provenance: Vec<(String, String)>,
    /// Inputs: role, file (escaped HTML that may break only after a `/`), the first
    /// [`SHORT_HASH`] hex digits of its SHA-256.
    pub inputs: Vec<(String, String, String)>,
    /// Glossary: each figure's name on the page, and what it is (formula, field names).
    pub glossary: Vec<(String, String)>,
    /// Model: class, height, k, X0, Recall(0).
    pub model: Vec<(String, String, String, String, String)>,
    /// Plain-language limitations.
    pub limitations: Vec<String>,
}

/// How many hex digits of an input's SHA-256 the page shows (manifest.json has all 64):
/// 48 bits, enough to tell a site's files apart by eye.
pub const SHORT_HASH: usize = 12;

/// An input file's path as escaped HTML that a line may break only after a `/`, so a
/// file name is never broken.
pub fn breakable_path(path: &str) -> String {
    super::svg::esc(path).replace('/', "/<wbr>")
}

/// The glossary: every figure of the page in its words, with the formula's name and the
/// field that holds it in summary.json and the GIS layers (zones.geojson, report.gpkg,
/// zones.csv).
pub fn glossary(reference: &str) -> Vec<(String, String)> {
    [
        ("expected remaining", "The number of items probably still in the zone: the mean of the zero-inflated negative-binomial posterior of the items not found, given the finds and the zone's detectability, with the item density fitted across the site's zones by empirical Bayes. Field: remaining_expected."),
        ("95 % interval", "The central 95 % of that posterior: the number remaining lies in it with probability 0.95. Fields: remaining_lo_95, remaining_hi_95."),
        ("P(at least one remains)", "The posterior probability that one item or more remains in the zone, 1 − P(R = 0). Field: remaining_p_any."),
        ("expected remaining / ha", "Expected remaining divided by the zone's area in hectares; the default ranking. Field: remaining_expected_per_ha."),
        ("detectability", "The probability that the detector sees a surface item on the ground given the vegetation over it, the paper's sigmoid of foliar cover (Eq. 5), averaged over the zone's area (ground not imaged counts as 0), calibrated to field recall when there is a calibration. Fields: calibrated_detectability, else mean_detectability."),
        ("imaged", "The share of the zone's area imaged with a valid detectability. Field: imaged_fraction."),
        ("found", "Detections at or above the score threshold inside the zone. Field: n_found."),
        ("Hv, Fcover", "Vegetation height above ground (DSM minus its morphological ground estimate, in cm) and foliar cover above the object's height (%), the zone's mean (and 95th percentile of Hv). Fields: hv_mean_m, hv_p95_m, fcover_mean_pct."),
        ("map detectability", "The detectability as the map gives it, before any calibration. Field: mean_detectability."),
        ("expected total (n/D̄)", "Diagnostic: each find divided by its class's mean detectability over the zone, a ratio estimator. Field: expected_total_per_area."),
        ("HT total ± SE", "Diagnostic: the Horvitz–Thompson estimator, the sum of 1/p over the finds at each find's own detectability p, with its standard error. Fields: expected_total_ht, ht_std_error."),
        ("95 % upper bound (map)", "Diagnostic: the largest number present still consistent, at 95 % (one-sided binomial bound), with finding only what was found at the map's detectability. Field: upper_bound_95."),
        ("chance one item is missed (1 − D̄)", "Diagnostic: the probability that a single item in the zone goes unseen, one minus the mean detectability; not the probability that any item remains. Field: p_miss."),
        ("found / ha", "Diagnostic: finds per hectare. Field: found_per_ha."),
        ("field recall", "On sites with known items: the share of reference items matched by a detection, true positives ÷ (true positives + false negatives)."),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.replace("surface item", &format!("surface item (a {reference})"))))
    .collect()
}

/// The method's limitations, in plain words, for every report.
pub fn limitations() -> Vec<String> {
    [
        "Detectability only describes what vegetation hides from a camera looking straight down. It says nothing about buried mines, mines under debris or water, or mines the detector misses for other reasons (blur, light, shadow, camouflage, damage).",
        "Field recall runs below the synthetic prediction: across the paper's nine minefields observed recall was about 0.83 × predicted + 7 %. Read the estimates of undetected mines as lower bounds when the detector has not been validated on this site.",
        "The recall curve belongs to one detector and one object. The paper's curve is for YOLOv8 trained on PFM-1; other detectors and mine types need their own curve (clearsight calibrate).",
        "Vegetation height comes from the DSM alone, which merges small gaps in vegetation: modelled foliar cover runs about 1.5 × true cover (paper §4.1). Wind, DSM noise and bare-soil roughness add error (Hv ±3.3 cm, Fcover ±2 % in the paper).",
        "What remains assumes zones independent given the site's spread of densities, items within a zone scattered at random (clusters make a zone more variable than its interval says), and detectability right for the items actually there. A zone where nothing was found is evidence of absence only in proportion to its detectability.",
        "Ground the survey did not image (outside the DSM, nodata, masked) counts as detectability 0: a zone's mean detectability covers its whole area, and the 'imaged' column says how much of it was seen at all.",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}
