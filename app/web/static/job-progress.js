// Job progress: poll /web/jobs/<id>.json every 2 s while the job is queued or running, and
// update the page in place. Also: auto-submit the normal-band chooser (no inline handlers: CSP).
(function () {
  "use strict";
  var box = document.getElementById("job");
  function show(job) {
    document.getElementById("job-state").textContent = job.state;
    document.getElementById("job-state").className = "state " + job.state;
    document.getElementById("job-attempts").textContent = job.attempts;
    var fraction = job.progress || (job.state === "succeeded" ? 1 : 0);
    document.getElementById("job-progress").value = fraction;
    document.getElementById("job-percent").textContent = Math.round(fraction * 100) + " %";
    var error = document.getElementById("job-error");
    error.hidden = !job.error;
    error.textContent = job.error || "";
    document.getElementById("job-done").hidden = job.state !== "succeeded";
    var link = document.getElementById("job-report");
    if (link && job.fit_id) { link.href = link.href.split("?")[0].split("#")[0] + "?fit=" + job.fit_id + "#fit"; }
    box.dataset.state = job.state;
  }
  function poll() {
    if (box.dataset.state !== "queued" && box.dataset.state !== "running") { return; }
    fetch(box.dataset.jobUrl, {credentials: "same-origin", cache: "no-store"})
      .then(function (r) { if (r.status === 401) { window.location = "/web/sign-in"; } return r.json(); })
      .then(function (job) { show(job); setTimeout(poll, 2000); })
      .catch(function () { setTimeout(poll, 5000); });
  }
  if (box) { setTimeout(poll, 2000); }
})();
