//! What every chart shares around its plot: a title that fits, a legend beside
//! the plot (never over the data: the plot area is narrowed to make room for
//! it), and tick labels without needless decimals.

use plotters::prelude::*;

use super::{Area, DrawError, FAMILY};

/// The swatch of a legend entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    /// A line of this width.
    Line(u32),
    /// A filled box (a bar, a band).
    Box,
    /// A hatched box (an n/a slot).
    Hatched,
    /// A dot.
    Dot,
}

/// One legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Its text.
    pub name: String,
    /// Its colour.
    pub color: RGBColor,
    /// How it is drawn.
    pub swatch: Swatch,
}

/// Legend text size [px].
const LEGEND_FONT: u32 = 15;
/// Height of one legend line [px].
const LINE_H: i32 = 22;
/// Width of a swatch and the gap after it [px].
const SWATCH_W: i32 = 34;

/// Approximate width of `text` at `size` px in DejaVu Sans (about 0.58 em per
/// character): enough to reserve room, not to typeset.
fn text_width(text: &str, size: u32) -> u32 {
    (text.chars().count() as f64 * 0.58 * size as f64).ceil() as u32
}

/// Draws the title on top of `area` at the largest size up to 24 px that fits
/// its width, and returns the area below it.
pub fn titled<'a>(area: &Area<'a>, title: &str) -> Result<Area<'a>, DrawError> {
    let (w, _) = area.dim_in_pixel();
    let mut size = 24u32;
    while size > 11 && text_width(title, size) + 24 > w {
        size -= 1;
    }
    area.titled(title, (FAMILY, size))
        .map_err(|e| DrawError(e.to_string()))
}

/// The width of a legend column that holds `names` \[px\].
pub fn column_width<'n>(names: impl IntoIterator<Item = &'n str>) -> u32 {
    let widest = names
        .into_iter()
        .map(|n| text_width(n, LEGEND_FONT))
        .max()
        .unwrap_or(0);
    widest + SWATCH_W as u32 + 24
}

/// Splits `area` into the plot (left) and the legend's column (right), the
/// column `width` wide (default: as wide as the longest entry), at most 40 %
/// of the area; no entries and no width: the whole area is the plot. Panels
/// stacked over one another pass the same width so that their x axes line up.
pub fn beside<'a>(
    area: &Area<'a>,
    entries: &[Entry],
    width: Option<u32>,
) -> (Area<'a>, Option<Area<'a>>) {
    if entries.is_empty() && width.is_none() {
        return (area.clone(), None);
    }
    let (w, _) = area.dim_in_pixel();
    let col = width
        .unwrap_or_else(|| column_width(entries.iter().map(|e| e.name.as_str())))
        .min(w * 2 / 5);
    let (plot, legend) = area.split_horizontally(w - col);
    (plot, Some(legend))
}

/// Draws the entries down the legend's column, from the top; a name longer
/// than the column is shortened with "…".
pub fn draw(area: &Area, entries: &[Entry]) -> Result<(), DrawError> {
    let e = |x: &dyn std::fmt::Display| DrawError(x.to_string());
    let (w, _) = area.dim_in_pixel();
    let room = (w as i32 - SWATCH_W - 12).max(20) as u32;
    let font = (FAMILY, LEGEND_FONT).into_font().color(&BLACK);
    for (i, en) in entries.iter().enumerate() {
        let y = 24 + i as i32 * LINE_H;
        let x = 4;
        let c = en.color;
        match en.swatch {
            Swatch::Line(width) => area
                .draw(&PathElement::new(
                    vec![(x, y), (x + 24, y)],
                    c.stroke_width(width),
                ))
                .map_err(|x| e(&x))?,
            Swatch::Box => area
                .draw(&Rectangle::new([(x, y - 7), (x + 24, y + 7)], c.filled()))
                .map_err(|x| e(&x))?,
            Swatch::Hatched => {
                area.draw(&Rectangle::new(
                    [(x, y - 7), (x + 24, y + 7)],
                    c.stroke_width(1),
                ))
                .map_err(|x| e(&x))?;
                for k in 0..4 {
                    let x0 = x + k * 6;
                    area.draw(&PathElement::new(
                        vec![(x0, y + 7), (x0 + 6, y - 7)],
                        c.stroke_width(1),
                    ))
                    .map_err(|x| e(&x))?;
                }
            }
            Swatch::Dot => area
                .draw(&Circle::new((x + 12, y), 5, c.filled()))
                .map_err(|x| e(&x))?,
        }
        let mut name = en.name.clone();
        while text_width(&name, LEGEND_FONT) > room && name.chars().count() > 2 {
            name.pop();
            name.pop();
            name.push('…');
        }
        area.draw(&Text::new(name, (x + SWATCH_W, y - 8), font.clone()))
            .map_err(|x| e(&x))?;
    }
    Ok(())
}

/// A tick label without needless decimals: `2000`, `50`, `0.25`, `-1.5`
/// (at most 4 decimals; what rounds to zero is `0`).
pub fn tick(v: &f64) -> String {
    let v = *v;
    if !v.is_finite() {
        return String::new();
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_lose_needless_decimals() {
        assert_eq!(tick(&2000.0), "2000");
        assert_eq!(tick(&50.0), "50");
        assert_eq!(tick(&0.25), "0.25");
        assert_eq!(tick(&-1.5), "-1.5");
        assert_eq!(tick(&-0.00001), "0");
        assert_eq!(tick(&0.0), "0");
        assert_eq!(tick(&120.0), "120");
    }
}
