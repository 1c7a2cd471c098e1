// Per-drone colours shared by the camera view and the 3D view: drone i and its target (formation
// slot or path point) use the same colour, as in the paper's targeting task (Fig. 9).

export const PALETTE = ["#38bdf8", "#f472b6", "#facc15", "#4ade80", "#a78bfa", "#fb923c", "#2dd4bf", "#e879f9"];
export const LANDED_COLOUR = "#5b6577";
export const EMERGENCY_COLOUR = "#ff2d55";
export const SUGGESTION_COLOUR = "#a3e635"; // a shape suggested for a stroke (shape assist)

export function droneCss(i) {
  if (i < PALETTE.length) return PALETTE[i];
  const hue = Math.round((((i * 0.618034) % 1) + 1) % 1 * 360);
  return `hsl(${hue}, 75%, 62%)`;
}
