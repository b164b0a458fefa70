//! The comparison page (`index.html` of `wisp compare`): one self-contained HTML file, every
//! picture inlined as a PNG data URI, that flips between the reference and each method's image,
//! their relative-error and FLIP maps, with zoomed crops of the four corners, the convergence
//! plot and the summary table. Keys: `1`-`9` (or the left and right arrows) choose the picture,
//! `i`, `e` and `f` the layer (image, relative error, FLIP); a `#N` or `#N-e` fragment opens
//! the page on picture `N` (0 the reference) and a layer, which is how a headless browser
//! checks the flipping.

use anyhow::{anyhow, Result};
use base64::Engine;
use image::RgbImage;
use std::fmt::Write;

/// One picture of the page: its label, its tone-mapped image and, for a method, its maps.
pub struct PageEntry {
    pub label: String,
    pub image: RgbImage,
    /// Relative error against the reference, false-coloured (`None` for the reference).
    pub error: Option<RgbImage>,
    /// The HDR-FLIP map (`None` for the reference).
    pub flip: Option<RgbImage>,
}

/// A PNG data URI of `img`.
fn data_uri(img: &RgbImage) -> Result<String> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| anyhow!("encoding a PNG for the page: {e}"))?;
    Ok(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    ))
}

/// `text` with the five characters HTML gives meaning escaped.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

/// The page: `title`, the `entries` (the reference first), the convergence plot's PNG bytes and
/// the summary table (`columns`, `rows` of text cells).
pub fn comparison_page(
    title: &str,
    entries: &[PageEntry],
    convergence_png: Option<&[u8]>,
    columns: &[&str],
    rows: &[Vec<String>],
) -> Result<String> {
    let first = entries
        .first()
        .ok_or_else(|| anyhow!("a comparison page needs at least the reference"))?;
    let (w, h) = first.image.dimensions();
    // Every layer of every entry, as [image, error, flip] data URIs ("" where absent).
    let mut layers = String::from("[");
    for e in entries {
        let uri = |img: &Option<RgbImage>| img.as_ref().map(data_uri).transpose();
        let (error, flip) = (uri(&e.error)?, uri(&e.flip)?);
        let _ = write!(
            layers,
            "[\"{}\",\"{}\",\"{}\"],",
            data_uri(&e.image)?,
            error.unwrap_or_default(),
            flip.unwrap_or_default()
        );
    }
    layers.push(']');
    let mut buttons = String::new();
    for (i, e) in entries.iter().enumerate() {
        let _ = write!(
            buttons,
            "<button class=\"pick\" data-index=\"{i}\" onclick=\"show({i}, layer)\">{} {}</button>",
            i + 1,
            escape(&e.label)
        );
    }
    let mut table = String::from("<table><tr>");
    for c in columns {
        let _ = write!(table, "<th>{}</th>", escape(c));
    }
    table.push_str("</tr>");
    for row in rows {
        table.push_str("<tr>");
        for cell in row {
            let _ = write!(table, "<td>{}</td>", escape(cell));
        }
        table.push_str("</tr>");
    }
    table.push_str("</table>");
    let plot = match convergence_png {
        Some(png) => format!(
            "<h2>relMSE against time</h2><img id=\"convergence\" alt=\"convergence\" \
             src=\"data:image/png;base64,{}\">",
            base64::engine::general_purpose::STANDARD.encode(png)
        ),
        None => String::new(),
    };
    // Crops: each corner an eighth of the image wide, shown four times larger.
    let crop = (w / 8).max(1);
    let zoom = 4;
    let mut crops = String::new();
    for (name, x, y) in [
        ("top left", 0, 0),
        ("top right", w - crop, 0),
        ("bottom left", 0, h.saturating_sub(crop)),
        ("bottom right", w - crop, h.saturating_sub(crop)),
    ] {
        let _ = write!(
            crops,
            "<figure><div class=\"crop\" style=\"width:{s}px;height:{s}px;\
             background-size:{bw}px {bh}px;background-position:-{px}px -{py}px\"></div>\
             <figcaption>{name}</figcaption></figure>",
            s = crop * zoom,
            bw = w * zoom,
            bh = h * zoom,
            px = x * zoom,
            py = y * zoom,
        );
    }
    let title = escape(title);
    Ok(format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; background: #202020; color: #e0e0e0; margin: 1em; }}
button {{ margin: 0 0.3em 0.3em 0; padding: 0.3em 0.6em; }}
button.on {{ background: #ffd060; }}
#view {{ image-rendering: pixelated; }}
#view {{ width: {vw}px; height: {vh}px; display: block; margin: 0.5em 0; }}
.crop {{ background-repeat: no-repeat; image-rendering: pixelated; }}
figure {{ display: inline-block; margin: 0 1em 0 0; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #555; padding: 0.2em 0.5em; }}
</style></head>
<body>
<h1>{title}</h1>
<p>Keys: 1-9 or the arrows choose the picture; i, e, f the layer (image, relative error, HDR-FLIP).</p>
<div id="pictures">{buttons}</div>
<div id="layers"><button class="layer" data-layer="0" onclick="show(current, 0)">i image</button><button class="layer" data-layer="1" onclick="show(current, 1)">e relative error</button><button class="layer" data-layer="2" onclick="show(current, 2)">f HDR-FLIP</button></div>
<p id="caption"></p>
<img id="view" alt="picture" data-index="0" data-layer="0">
<div id="crops">{crops}</div>
{plot}
<h2>Summary</h2>
{table}
<script>
const layers = {layers};
const labels = {labels};
let current = 0, layer = 0;
function show(i, l) {{
  i = Math.max(0, Math.min(layers.length - 1, i));
  if (!layers[i][l]) {{ l = 0; }}
  current = i; layer = l;
  const view = document.getElementById("view");
  view.src = layers[i][l];
  view.dataset.index = i; view.dataset.layer = l;
  document.getElementById("caption").textContent =
    labels[i] + " (" + ["image", "relative error", "HDR-FLIP"][l] + ")";
  for (const c of document.querySelectorAll(".crop")) {{ c.style.backgroundImage = "url(" + layers[i][l] + ")"; }}
  for (const b of document.querySelectorAll("button.pick")) {{ b.classList.toggle("on", +b.dataset.index === i); }}
  for (const b of document.querySelectorAll("button.layer")) {{ b.classList.toggle("on", +b.dataset.layer === l); }}
}}
document.addEventListener("keydown", (e) => {{
  if (e.key >= "1" && e.key <= "9") {{ show(+e.key - 1, layer); }}
  else if (e.key === "ArrowRight") {{ show(current + 1, layer); }}
  else if (e.key === "ArrowLeft") {{ show(current - 1, layer); }}
  else if (e.key === "i") {{ show(current, 0); }}
  else if (e.key === "e") {{ show(current, 1); }}
  else if (e.key === "f") {{ show(current, 2); }}
}});
const m = /^#(\d+)(?:-([ef]))?$/.exec(location.hash);
show(m ? +m[1] : 0, m && m[2] ? (m[2] === "e" ? 1 : 2) : 0);
</script>
</body></html>
"#,
        vw = w.max(256),
        vh = h * w.max(256) / w.max(1),
        labels = json_strings(entries.iter().map(|e| e.label.as_str())),
    ))
}

/// A JSON array of strings (for the script), escaped so that no `</script>` can end it early.
fn json_strings<'a>(items: impl Iterator<Item = &'a str>) -> String {
    let items: Vec<&str> = items.collect();
    serde_json::to_string(&items)
        .unwrap_or_else(|_| "[]".into())
        .replace('<', "\\u003c")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(label: &str, v: u8, maps: bool) -> PageEntry {
        let img = RgbImage::from_pixel(8, 8, image::Rgb([v, v, v]));
        PageEntry {
            label: label.into(),
            image: img.clone(),
            error: maps.then(|| img.clone()),
            flip: maps.then_some(img),
        }
    }

    /// Every picture and map is inlined, each method gets a button, labels are escaped (no
    /// markup or early `</script>` from a `--with` label), and the table has its rows.
    #[test]
    fn the_page_holds_every_picture_and_escapes_labels() {
        let entries = [
            entry("reference", 10, false),
            entry("vpl", 20, true),
            entry("x</script><b>", 30, true),
        ];
        let rows = vec![vec!["vpl".to_string(), "1e-3".to_string()]];
        let page = comparison_page("t<1>", &entries, Some(&[1, 2, 3]), &["m", "e"], &rows).unwrap();
        // Three images, two error maps, two FLIP maps and the plot.
        assert_eq!(page.matches("data:image/png;base64,").count(), 8);
        assert_eq!(page.matches("class=\"pick\"").count(), 3);
        assert!(!page.contains("<b>") && !page.contains("x</script>"));
        assert!(page.contains("t&lt;1&gt;"));
        assert_eq!(page.matches("<tr>").count(), 2);
        assert_eq!(page.matches("</script>").count(), 1);
    }

    #[test]
    fn a_page_needs_the_reference() {
        assert!(comparison_page("t", &[], None, &[], &[]).is_err());
    }
}
