// Past jobs, newest first: open one (its scenario into the editor, its result if done),
// delete one (a queued or running job is cancelled first).

import { del, describe, getJSON } from "./http.js";
import { esc } from "./html.js";

const $ = (sel) => document.querySelector(sel);

export class History {
  constructor({ onOpen }) {
    this.onOpen = onOpen;
    $("#history-refresh").addEventListener("click", () => this.refresh());
  }

  async refresh() {
    const errors = $("#history-errors");
    try {
      const list = await getJSON("/plan?limit=100");
      errors.hidden = true;
      $("#history-count").textContent = `${list.count} job${list.count === 1 ? "" : "s"}`
        + (list.count > list.data.length ? `, newest ${list.data.length} shown` : "");
      $("#history tbody").replaceChildren(...list.data.map((job) => this.row(job)));
    } catch (err) {
      errors.hidden = false;
      errors.textContent = describe(err);
    }
  }

  row(job) {
    const tr = document.createElement("tr");
    tr.dataset.job = job.id;
    const when = new Date(job.created_at * 1000).toLocaleString();
    tr.innerHTML = `<td class="small">${esc(when)}</td><td>${esc(job.scenario)}</td>`
      + `<td class="status-${esc(job.status)}">${esc(job.status)}</td>`
      + `<td><button type="button" class="link open">open</button>`
      + `<button type="button" class="link delete" aria-label="delete job ${esc(job.id)}">delete</button></td>`;
    tr.querySelector(".open").addEventListener("click", () => this.onOpen(job.id));
    tr.querySelector(".delete").addEventListener("click", () => this.remove(job));
    return tr;
  }

  async remove(job) {
    const running = job.status === "queued" || job.status === "running";
    const question = running
      ? `Job ${job.id} (${job.scenario}) is ${job.status}: cancel it and delete it with its files?`
      : `Delete job ${job.id} (${job.scenario}, ${job.status}) and its files?`;
    if (!window.confirm(question)) return;
    const errors = $("#history-errors");
    try {
      if (running) await del(`/plan/${job.id}`);
      await del(`/plan/${job.id}?purge=true`);
      errors.hidden = true;
    } catch (err) {
      errors.hidden = false;
      errors.textContent = describe(err);
    }
    await this.refresh();
  }
}
