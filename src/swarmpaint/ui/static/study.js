// The user-study parts of the operator screen (issue 11), shown while a snapshot carries a
// "study" block: the study bar (participant, condition, task, trial k of n, the message and the
// last score, and "Start trial" when a trial is ready) and, after each condition, the
// questionnaire as a form over the page: one row per rated item with its anchors (a radio group
// 1..7 on the paper's Likert scale, a slider 0..100 on the NASA scale), the TLX pairwise
// comparisons when asked, the preferred condition, comments, and Submit. The EMERGENCY LAND
// button stays above the form. The ground-truth pattern and the targets are drawn by the camera
// view and the 3D view in PATTERN_COLOUR (red, as the paper's Fig. 4 draws the ground truth).

export const PATTERN_COLOUR = "#ef4444";
const NEXT_KEY = "n";

const $ = (id) => document.getElementById(id);
const pretty = (v) => String(v ?? "—").replaceAll("_", " ");
const el = (tag, props = {}, ...children) => {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
};

function centimetres(v) { return v == null ? null : `${(100 * v).toFixed(1)} cm`; }

function scoreText(score) {
  if (!score) return "";
  const parts = [
    ["mean", centimetres(score.mean_error_m)],
    ["max", centimetres(score.max_error_m)],
    ["RMSE", centimetres(score.rmse_m)],
    ["centroid", centimetres(score.centroid_error_m)],
    ["time", score.time_s == null ? null : `${score.time_s.toFixed(1)} s`],
  ].filter(([, v]) => v != null);
  return parts.length ? "last: " + parts.map(([k, v]) => `${k} ${v}`).join(" · ") : "";
}

// A questionnaire's identity: the form is rebuilt only when it changes, so what the participant
// entered survives every snapshot.
function formKey(q) { return JSON.stringify(q); }

export class StudyPanel {
  constructor(send) {
    this.send = send;
    this.study = null;
    this.formKey = "";
    this.titles = {};
    this.debug = { state: null, formsBuilt: 0, submitted: [], refusals: [] };
    $("btn-study-next").addEventListener("click", (ev) => { this.next(); ev.currentTarget.blur(); });
    $("study-form").addEventListener("submit", (ev) => { ev.preventDefault(); this.submit(); });
    // A refusal is about the answers as they were sent: it goes once the participant changes one.
    $("study-form").addEventListener("input", () => this.showRefusal(""));
  }

  update(snapshot) {
    const s = snapshot.study || null;
    this.study = s;
    this.debug.state = s?.state ?? null;
    $("study").hidden = !s;
    document.body.classList.toggle("studying", !!s);
    const q = s?.state === "questionnaire" ? s.questionnaire : null;
    this.showForm(q);
    if (!s) return;
    $("study").dataset.state = s.state;
    $("study-participant").textContent = s.participant ?? "—";
    $("study-condition").textContent = pretty(s.condition);
    $("study-task").textContent = [s.task, s.item].filter(Boolean).map(pretty).join(" · ") || "—";
    $("study-trial").textContent = s.trial != null && s.trials ? `${s.trial} / ${s.trials}` : "—";
    $("study-message").textContent = s.message || "";
    $("study-score").textContent = scoreText(s.last_score);
    $("btn-study-next").hidden = s.state !== "ready";
  }

  // Keys typed into the questionnaire stay there (Space, letters); N starts a ready trial.
  // True when the key is handled here and the page's own shortcuts must not see it.
  onKey(ev) {
    if (this.inForm(ev)) return true;
    if (this.study?.state === "ready" && ev.key.toLowerCase() === NEXT_KEY) {
      ev.preventDefault();
      this.next();
      return true;
    }
    return false;
  }

  inForm(ev) { return !$("study-q").hidden && $("study-q").contains(ev.target); }

  // The server's answer to an action this page sent (in the order sent).
  onResult(msg, type) {
    if (type !== "study_answers" || msg.ok) return;
    this.debug.refusals.push(msg.reason);
    this.showRefusal(msg.reason);
  }

  next() { this.send({ type: "study_next" }); }

  showForm(q) {
    const modal = $("study-q");
    const opening = modal.hidden && !!q;
    modal.hidden = !q;
    if (!q) { this.formKey = ""; return; }
    modal.style.setProperty("--flightbar-h", `${$("flightbar").offsetHeight}px`);
    const key = formKey(q);
    if (key !== this.formKey) {
      this.formKey = key;
      this.showRefusal("");
      this.buildForm(q);
    }
    // The study's word on the answers sent (e.g. which item is missing), or its prompt.
    const message = this.study.message || "";
    if (message !== $("study-q-message").textContent) {
      $("study-q-message").textContent = message;
      this.flagRow(message);
    }
    if (opening) modal.querySelector("input, textarea, button")?.focus();
  }

  showRefusal(text) {
    $("study-q-error").textContent = text;
    $("study-q-error").hidden = !text;
    if (text) this.flagRow(text);
  }

  // Outline (and scroll to) the row a refusal names, e.g. "answers.tlx.frustration is missing".
  flagRow(text) {
    const form = $("study-form");
    for (const row of form.querySelectorAll(".q-flag")) row.classList.remove("q-flag");
    const named = /answers\.([a-z_]+)(?:\.(\S+))?/.exec(text);
    if (!named) return;
    const name = named[2] ? `${named[1]}.${named[2]}` : named[1];
    const input = [...form.querySelectorAll("input, textarea")].find((i) => i.name === name);
    const row = input?.closest(".q-pair, .q-item");
    if (!row) return;
    row.classList.add("q-flag");
    row.scrollIntoView({ block: "nearest" });
  }

  buildForm(q) {
    this.debug.formsBuilt++;
    this.titles = Object.fromEntries(q.items.map((i) => [i.id, i.title || pretty(i.id)]));
    $("study-q-title").textContent = `Questionnaire · ${pretty(q.condition)}`;
    $("study-q-scale").textContent = q.scale === "nasa" ? "0 to 100 in steps of 5" : "1 to 7";
    const rows = q.items.map((item) => this.itemRow(item));
    if (q.pairs?.length) rows.push(this.pairsBlock(q.pairs));
    if (q.preference?.length) rows.push(this.choiceRow("preference", "Which did you prefer?", q.preference.map((c) => [c, pretty(c)])));
    if (q.comments) rows.push(this.commentsRow());
    $("study-fields").replaceChildren(...rows);
  }

  itemRow(item) {
    const name = `${item.questionnaire}.${item.id}`;
    const legend = el("legend", {}, el("b", { textContent: item.title || pretty(item.id) }), el("span", { className: "q-text", textContent: item.text }));
    const low = el("span", { className: "q-anchor", textContent: item.low });
    const high = el("span", { className: "q-anchor", textContent: item.high });
    const control = item.max - item.min <= 10 * item.step ? this.radios(name, item) : this.slider(name, item);
    return el("fieldset", { className: "q-item", name }, legend, el("div", { className: "q-scale" }, low, control, high));
  }

  radios(name, item) {
    const group = el("div", { className: "q-radios", role: "radiogroup" });
    group.setAttribute("aria-label", `${item.title}: ${item.min} ${item.low} to ${item.max} ${item.high}`);
    for (let v = item.min; v <= item.max; v += item.step) {
      group.append(el("label", { className: "q-radio" }, el("input", { type: "radio", name, value: String(v) }), el("span", { textContent: String(v) })));
    }
    return group;
  }

  // A range input has no "unanswered" position: it counts as answered once moved (arrow keys or
  // mouse); until then its value shows as a dash and it is left out of the answers.
  slider(name, item) {
    const input = el("input", { type: "range", name, min: item.min, max: item.max, step: item.step, value: String((item.min + item.max) / 2), className: "q-range unset" });
    input.setAttribute("aria-label", `${item.title}: ${item.min} ${item.low} to ${item.max} ${item.high}`);
    const out = el("output", { className: "q-value", textContent: "—" });
    input.addEventListener("input", () => { input.classList.remove("unset"); out.textContent = input.value; });
    return el("div", { className: "q-slider" }, input, out);
  }

  pairsBlock(pairs) {
    const rows = pairs.map(([a, b]) => {
      const name = `tlx_pairs.${a}|${b}`;
      const option = (v) => el("label", { className: "q-radio wide" }, el("input", { type: "radio", name, value: v }), el("span", { textContent: this.titles[v] || pretty(v) }));
      const group = el("div", { className: "q-radios", role: "radiogroup" }, option(a), el("span", { className: "q-or", textContent: "or" }), option(b));
      group.setAttribute("aria-label", `${this.titles[a]} or ${this.titles[b]}`);
      return el("div", { className: "q-pair" }, group);
    });
    const legend = el("legend", {}, el("b", { textContent: "Which contributed more to the workload?" }), el("span", { className: "q-text", textContent: "For each pair, choose the one that mattered more in this task." }));
    return el("fieldset", { className: "q-item q-pairs" }, legend, el("div", { className: "q-pair-grid" }, ...rows));
  }

  choiceRow(name, title, choices) {
    const group = el("div", { className: "q-radios", role: "radiogroup" });
    group.setAttribute("aria-label", title);
    for (const [value, label] of choices) group.append(el("label", { className: "q-radio wide" }, el("input", { type: "radio", name, value }), el("span", { textContent: label })));
    return el("fieldset", { className: "q-item" }, el("legend", {}, el("b", { textContent: title })), group);
  }

  commentsRow() {
    const area = el("textarea", { name: "comments", rows: 3, maxLength: 2000, placeholder: "anything you want to add (optional)" });
    area.setAttribute("aria-label", "comments");
    return el("fieldset", { className: "q-item" }, el("legend", {}, el("b", { textContent: "Comments" })), area);
  }

  // The form's answers in the shape of the study_answers action: unanswered items left out, so
  // the server names what is missing.
  answers() {
    const form = $("study-form");
    const out = {};
    for (const input of form.querySelectorAll("input[type=radio]:checked, input[type=range]:not(.unset)")) {
      const [group, ...rest] = input.name.split(".");
      const id = rest.join(".");
      if (!id) { out[group] = input.value; continue; }
      out[group] ??= {};
      out[group][id] = group === "tlx_pairs" ? input.value : Number(input.value);
    }
    for (const group of ["tlx", "likert"]) if (form.querySelector(`fieldset[name^="${group}."]`)) out[group] ??= {};
    if (form.querySelector("fieldset.q-pairs")) out.tlx_pairs ??= {};
    const comments = form.querySelector("textarea[name=comments]");
    if (comments) out.comments = comments.value;
    return out;
  }

  submit() {
    const q = this.study?.questionnaire;
    if (!q) return;
    this.showRefusal("");
    const action = { type: "study_answers", condition: q.condition, answers: this.answers() };
    this.debug.submitted.push(action);
    this.send(action);
  }
}
