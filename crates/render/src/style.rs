//! The drawing styles (`view.style`), declared once: each style's name (the
//! config's and OSC's word), its label in the panel, the reference's text,
//! and the layers it draws. Every list of styles (the panel's choice, key
//! V's round, OSC's help, the config reference, the soak's messages) come
//! from here; a new style does not compile until each `match` below has its
//! arm, and then appears everywhere.

/// How the particles are drawn (`view.style`).
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    strum::VariantArray,
)]
#[serde(rename_all = "snake_case")]
pub enum DrawStyle {
    /// Every particle an unshaded hexagon, as the paper drew them.
    Hexagons,
    /// The particles as one continuous liquid: a smooth surface, no gaps
    /// inside, colours mixing where bodies meet.
    Liquid,
    /// The liquid, with each jelly body that has a picture drawn as the
    /// visitor's picture on its deforming lattice (what
    /// [`crate::ParticlePipeline::set_pictures`] was given). The default:
    /// side by side with `liquid`, a body reads as the visitor (hair,
    /// hands, the lines of their clothes) instead of a blur of their
    /// colours.
    #[default]
    Picture,
}

/// What a style draws over the tank, in this order: the particles as
/// hexagons (always: the visitor's shadow is a hexagon in every style, and
/// without the liquid every particle is one), the water as one liquid, the
/// jelly bodies' pictures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layers {
    /// The liquid field and its composite (`liquid.rs`).
    pub liquid: bool,
    /// The bodies' pictures on their lattices (`pictures.rs`).
    pub pictures: bool,
}

impl DrawStyle {
    /// Every style, in the order they are declared: the panel's order and
    /// key V's.
    pub const ALL: &'static [DrawStyle] = <Self as strum::VariantArray>::VARIANTS;

    /// The style after this one in [`Self::ALL`], round again (key V).
    pub fn next(self) -> DrawStyle {
        let at = Self::ALL.iter().position(|&s| s == self).unwrap_or(0);
        Self::ALL[(at + 1) % Self::ALL.len()]
    }

    /// The name `view.style` and OSC's `/rutsubo/style` take.
    pub fn name(self) -> &'static str {
        match self {
            DrawStyle::Hexagons => "hexagons",
            DrawStyle::Liquid => "liquid",
            DrawStyle::Picture => "picture",
        }
    }

    /// What the config reference says the style looks like.
    pub fn about(self) -> &'static str {
        match self {
            DrawStyle::Hexagons => "each particle a hexagon, as the paper drew them",
            DrawStyle::Liquid => "water as one smooth liquid, colours mixing where bodies meet",
            DrawStyle::Picture => {
                "the liquid, each jelly body drawn as the visitor's picture on its wobbling lattice"
            }
        }
    }

    /// The layers it draws.
    pub fn layers(self) -> Layers {
        match self {
            DrawStyle::Hexagons => Layers {
                liquid: false,
                pictures: false,
            },
            DrawStyle::Liquid => Layers {
                liquid: true,
                pictures: false,
            },
            DrawStyle::Picture => Layers {
                liquid: true,
                pictures: true,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each style's name is the one serde reads, and key V visits every
    /// style once before coming round.
    #[test]
    fn names_are_the_config_words_and_v_visits_every_style() {
        for &style in DrawStyle::ALL {
            let read: DrawStyle =
                serde::Deserialize::deserialize(serde::de::value::StrDeserializer::<
                    serde::de::value::Error,
                >::new(style.name()))
                .unwrap();
            assert_eq!(read, style);
        }
        let mut seen = vec![DrawStyle::default()];
        while seen.len() <= DrawStyle::ALL.len() {
            seen.push(seen.last().unwrap().next());
        }
        assert_eq!(seen.first(), seen.last());
        for &style in DrawStyle::ALL {
            assert_eq!(
                seen.iter().filter(|&&s| s == style).count(),
                if style == seen[0] { 2 } else { 1 }
            );
        }
    }
}
