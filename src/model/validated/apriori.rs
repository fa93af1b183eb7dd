//! A priori enclosures: a box that provably holds every solution from a box of start states
//! over a step, by the Picard–Lindelöf test `X0 + [0, h] F(E) ⊆ E` with `F` an interval
//! extension of `f` (Moore 1966; Nedialkov, Jackson & Corliss 1999, §3).

use crate::math::interval::Interval;

/// Picard iterations before a step counts as too long for an a priori enclosure.
const APRIORI_ITERATIONS: usize = 30;

/// A box `E` with `x0 + [0, h] F(E) ⊆ E` for the interval extension `field`: then every
/// solution from `x0` stays in `E` over `[0, h]` (Picard–Lindelöf), and so also in that image,
/// which is returned (it is the tighter of the two). Picard iteration from the Euler guess,
/// each iterate widened by a tenth of its width (and a little more) before the test: with `h`
/// small enough for `F` to contract, a few iterations suffice. `Ok(None)` if the iteration
/// finds no enclosure, `Err` as soon as `field` fails (the expression systems say where f is
/// undefined).
pub fn apriori_box<E>(
    x0: &[Interval],
    h: f64,
    field: impl Fn(&[Interval]) -> std::result::Result<Vec<Interval>, E>,
) -> std::result::Result<Option<Vec<Interval>>, E> {
    let time = Interval::new(0.0, h);
    let picard = |e: &[Interval]| -> std::result::Result<Vec<Interval>, E> {
        let f = field(e)?;
        Ok(x0.iter().zip(&f).map(|(x, fi)| *x + *fi * time).collect())
    };
    let mut e = picard(x0)?;
    for _ in 0..APRIORI_ITERATIONS {
        let inflated: Vec<Interval> = e.iter().map(|i| i.inflated(0.1, 1e-12)).collect();
        let image = picard(&inflated)?;
        if image.iter().any(|i| !i.is_finite()) {
            return Ok(None);
        }
        if inflated.iter().zip(&image).all(|(outer, inner)| outer.contains(*inner)) {
            return Ok(Some(image));
        }
        e = image;
    }
    Ok(None)
}
