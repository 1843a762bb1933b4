openapi: 3.1.0
info:
  title: spall
  version: 0.1.0
  summary: Rolling-element bearing diagnosis from vibration.
  description: |
    Send raw housing acceleration and the shaft speed; spall answers healthy / outer-race fault / inner-race fault
    (and ball fault for models trained with it) with per-class scores and the physical evidence behind them.

    Every failure has the same JSON body, `{"error": {"code": "...", "message": "...", "field": "..."}}`, and every
    response carries an `x-request-id` header. Admin routes need `Authorization: Bearer <SPALL_ADMIN_TOKEN>` (the
    scheme in any case).

    Connection limits apply to every route: a request that is not valid HTTP/1.1 (a bad request line or header, a
    negative or doubled `Content-Length`) gets 400 and the connection closes; headers must arrive within
    `SPALL_HEADER_TIMEOUT_S` of the connection opening or of its previous response (also the idle keep-alive time);
    a declared body over `SPALL_MAX_BODY_BYTES` gets 413 before any of it is read; a body must start within
    `SPALL_BODY_TIMEOUT_S` and then average `SPALL_MIN_BODY_RATE` bytes/s, or gets 408; beyond
    `SPALL_MAX_CONNECTIONS` open connections the longest-idle one is closed, or a new one gets 503 when none is idle.

    **Operating point** (both diagnose routes and `spall diagnose`): what a file states (a WAV header's rate, a
    tachometer reading in a `.mat`) is a measurement; the request's `sample_rate_hz` and shaft speed fill what the
    file does not state. When both are given they must agree (rate within a relative 1e-9, speed within 1 %; the
    file's value is used), else the file is refused with 422 naming the field. The shaft frequency must be below the
    Nyquist frequency, and an analysis window (`window_s`, default the model's) must hold at least 2 shaft turns
    (bins of half an order, so lines 1 order apart stay apart): impossible values are 422 naming the field.
  license:
    name: MIT OR Apache-2.0
servers:
  - url: http://127.0.0.1:8080
tags:
  - name: diagnosis
  - name: models
  - name: machines
  - name: jobs
  - name: operations
paths:
  /v1/diagnose:
    post:
      tags: [diagnosis]
      operationId: diagnose
      summary: Diagnose one record of housing acceleration.
      description: |
        JSON body with the samples, or a binary body (`application/octet-stream`, little-endian f32 samples) with the
        same fields as query parameters. The record is cut into non-overlapping windows of `window_s` (default: the
        model's training window); each window is diagnosed and the record's scores are the mean of the windows'.
        Without `shaft_speed_rpm`/`shaft_speed_hz` the shaft speed is estimated from the record's spectrum within
        `speed_range_rpm` (default: the model's training range widened by 10 %) and used when confident; the answer's
        `speed` says which speed was used and where it came from. At most `SPALL_MAX_CONCURRENT_DIAGNOSES` diagnoses (records or batches) run at once; a request waits up to
        `SPALL_DIAGNOSIS_WAIT_S` for its turn before its body is read, then gets 503 with `Retry-After`. Samples must
        be finite and at most 1e30 in magnitude (isolated glitches far above the record are removed as spikes). With `Accept: image/svg+xml` (named before any JSON type) the answer
        is the picture of the evidence: the envelope spectrum in shaft orders up to the highest order the model reads
        (the record's mean over windows, or window `window`'s), the demodulation band in the title, a marker at every
        characteristic line labelled with its order and peak-to-background, and the label and scores in the caption.
      parameters:
        - $ref: '#/components/parameters/SampleRateQuery'
        - $ref: '#/components/parameters/ShaftSpeedRpmQuery'
        - $ref: '#/components/parameters/ShaftSpeedHzQuery'
        - $ref: '#/components/parameters/SpeedRangeQuery'
        - $ref: '#/components/parameters/ModelQuery'
        - $ref: '#/components/parameters/WindowQuery'
        - $ref: '#/components/parameters/IncludeQuery'
        - $ref: '#/components/parameters/EvidenceWindowQuery'
        - $ref: '#/components/parameters/UnitsQuery'
        - $ref: '#/components/parameters/IsoGroupQuery'
        - $ref: '#/components/parameters/MachineQuery'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/DiagnoseRequest'
          application/octet-stream:
            schema:
              type: string
              format: binary
              description: Little-endian IEEE 754 f32 samples; the length must be a multiple of 4 bytes.
      responses:
        '200':
          description: The diagnosis.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Diagnosis'
            image/svg+xml:
              schema:
                type: string
                description: A standalone SVG document (no script, no external font or image).
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
        '408': { $ref: '#/components/responses/Timeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/diagnose/files:
    post:
      tags: [diagnosis]
      operationId: diagnoseFiles
      summary: Diagnose a batch of recording files.
      description: |
        Multipart form: one or more `file` parts (.mat, Paderborn and CWRU layouts, .wav, .csv, .npy), and optional
        fields `shaft_speed_rpm`, `sample_rate_hz`, `channel`, `model`, `window_s` for files that do not carry them,
        and `speed_range_rpm` (`LO:HI`) where to estimate the speed of a file that states none and is sent without
        `shaft_speed_rpm` (see the operating point rule above; impossible form values fail the whole request with 422). One result per
        file in upload order; a bad file, or one whose own rate or speed disagrees with the form's, gets its own
        error entry and does not fail the others. A batch takes one diagnosis turn, like a record. A file larger than
        the whole `SPALL_UPLOAD_SPACE_BYTES` is 413; one that does not fit in what other uploads leave free is 503.
      parameters:
        - $ref: '#/components/parameters/IncludeQuery'
        - $ref: '#/components/parameters/EvidenceWindowQuery'
        - $ref: '#/components/parameters/UnitsQuery'
        - $ref: '#/components/parameters/IsoGroupQuery'
        - $ref: '#/components/parameters/MachineQuery'
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              properties:
                file:
                  type: array
                  items:
                    type: string
                    format: binary
                shaft_speed_rpm:
                  type: number
                sample_rate_hz:
                  type: number
                channel:
                  type: string
                model:
                  type: string
                window_s:
                  type: number
                speed_range_rpm:
                  type: string
                  description: '`LO:HI` in rpm, e.g. `1500:2000`.'
      responses:
        '200':
          description: One entry per uploaded file, in upload order.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BatchResult'
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
        '408': { $ref: '#/components/responses/Timeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/models:
    get:
      tags: [models]
      operationId: listModels
      summary: The loaded models and which one is the default.
      responses:
        '200':
          description: The models.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelList'
  /v1/models/{id}:
    get:
      tags: [models]
      operationId: getModel
      summary: One loaded model's metadata, or its file with `Accept - application/octet-stream`.
      description: >-
        With `application/octet-stream` acceptable and not preceded by JSON in `Accept`, the answer is the model file,
        as from `/v1/models/{id}/file`.
      parameters:
        - $ref: '#/components/parameters/ModelId'
      responses:
        '200':
          description: The model.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelSummary'
            application/octet-stream:
              schema:
                type: string
                format: binary
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
  /v1/admin/models/{id}:
    put:
      tags: [models]
      operationId: putModel
      summary: Upload a `.spall` model, validate it, and swap it in atomically.
      description: |
        The file is checked completely (format, checksum, metadata) and a diagnosis is run on a built-in reference
        signal before it replaces any model; in-flight requests finish on the model they started with. It is written
        to the models folder (temporary file, fsync, rename). `?default=true` makes it the default.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/ModelId'
        - name: default
          in: query
          required: false
          schema:
            type: boolean
      requestBody:
        required: true
        content:
          application/octet-stream:
            schema:
              type: string
              format: binary
      responses:
        '200':
          description: An existing model was replaced.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelSummary'
        '201':
          description: A new model was loaded.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelSummary'
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '408': { $ref: '#/components/responses/Timeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
    delete:
      tags: [models]
      operationId: deleteModel
      summary: Unload a model that is not the default.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/ModelId'
      responses:
        '204':
          description: Unloaded.
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
  /v1/admin/training-sets:
    post:
      tags: [jobs]
      operationId: startTrainingSet
      summary: Start a background job that simulates a training set (and optionally trains a candidate model).
      security:
        - adminToken: []
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TrainingSetRequest'
      responses:
        '202':
          description: Accepted; poll the job at `Location`.
          headers:
            Location:
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Job'
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '408': { $ref: '#/components/responses/Timeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '429': { $ref: '#/components/responses/TooMany' }
  /v1/jobs:
    get:
      tags: [jobs]
      operationId: listJobs
      summary: All jobs, oldest first.
      responses:
        '200':
          description: The jobs.
          content:
            application/json:
              schema:
                type: object
                required: [jobs]
                properties:
                  jobs:
                    type: array
                    items:
                      $ref: '#/components/schemas/Job'
  /v1/jobs/{id}:
    get:
      tags: [jobs]
      operationId: getJob
      summary: One job's state, progress and result.
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: The job.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Job'
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
    delete:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a queued or running job.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/JobId'
      responses:
        '200':
          description: Cancelled (a queued job at once; a running one stops at its next check).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Job'
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
  /v1/models/{id}/file:
    get:
      tags: [models]
      operationId: getModelFile
      summary: Download a loaded model as a `.spall` file.
      description: The file is written from the model as it is served, so it is the one answering diagnoses.
      parameters:
        - $ref: '#/components/parameters/ModelId'
      responses:
        '200':
          description: The model file.
          content:
            application/octet-stream:
              schema:
                type: string
                format: binary
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
  /v1/machines:
    get:
      tags: [machines]
      operationId: listMachines
      summary: The machines described to the service.
      responses:
        '200':
          description: The machines.
          content:
            application/json:
              schema:
                type: object
                required: [machines]
                properties:
                  machines:
                    type: array
                    items: { $ref: '#/components/schemas/MachineView' }
  /v1/machines/{id}:
    get:
      tags: [machines]
      operationId: getMachine
      summary: One machine's description, promoted model, candidates and recordings' count.
      parameters:
        - $ref: '#/components/parameters/MachineId'
      responses:
        '200':
          description: The machine.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/MachineView' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /v1/admin/machines/{id}:
    put:
      tags: [machines]
      operationId: putMachine
      summary: Describe a machine (create or replace).
      description: |
        The description as JSON (the fields of a machine TOML file). 201 when the machine is new, 200 when its
        description was replaced (its recordings, candidates and promoted model stay); with `create_only=true` an
        existing machine is 409, and so is any PUT of an id another request is creating at that moment (one
        creation of an id at a time: exactly one of racing creations answers 201). An `id` in the body that differs
        from the path's is 422. Stored under
        `SPALL_DATA_DIR/machines/<id>/` (written atomically) and loaded at start.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/MachineId'
        - name: create_only
          in: query
          required: false
          schema:
            type: boolean
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/Machine' }
      responses:
        '200':
          description: The description was replaced.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/MachineView' }
        '201':
          description: The machine was created.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/MachineView' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '408': { $ref: '#/components/responses/Timeout' }
        '409': { $ref: '#/components/responses/Conflict' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
    delete:
      tags: [machines]
      operationId: deleteMachine
      summary: Remove a machine and its recordings.
      description: >-
        The machine's folder (description and recordings) is removed. Models commissioned for it stay loaded (their
        metadata names the machine) until they are deleted with `DELETE /v1/admin/models/{id}`.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/MachineId'
      responses:
        '204':
          description: Removed.
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /v1/admin/machines/{id}/default-model:
    put:
      tags: [machines]
      operationId: promoteModel
      summary: Promote a loaded model to be the machine's default.
      description: >-
        From then on `POST /v1/diagnose?machine={id}` (and the batch route) use it unless a request names a `model`.
        A machine nothing was promoted for uses the service's default model.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/MachineId'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [model]
              properties:
                model: { type: string, description: A loaded model's id. }
      responses:
        '200':
          description: The machine, with its new default model.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/MachineView' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '408': { $ref: '#/components/responses/Timeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /v1/admin/machines/{id}/commission:
    post:
      tags: [machines, jobs]
      operationId: startCommission
      summary: Start a job that commissions the machine from its recordings.
      description: |
        The job runs what `spall commission` runs: a simulated set planned from the machine (its bearing, operating
        speeds, classes, load and sensor angle; outer race spalls inside and outside the load zone), each uploaded
        recording split in time into a training part (the healthy class and the healthy baseline) and a validation
        part, the recipe for simulated faults, and validation. It installs the candidate as `commission-<job id>`
        (its metadata records the machine and the report; it is not the default of anything until promoted) and
        answers `candidate_model_id`, the recordings used and `report`: inner cross-validation, false alarms on the
        held-out healthy parts, recall per class and spall size on a held-out simulated set, the simulated lines over
        the real background, warnings, the chosen parameters and the wall time per phase. An empty body takes every
        default. A machine without recordings is 409.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/MachineId'
      requestBody:
        required: false
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              properties:
                seed: { type: integer, minimum: 0 }
                calls: { type: integer, minimum: 1, maximum: 200, description: Bayesian-optimisation calls of each member (default 20). }
                members: { type: integer, minimum: 1, maximum: 16, description: 'Members of the model, one per draw of the simulated set, each searched and fitted on its own draw (default 3).' }
                threads: { type: integer, minimum: 0, maximum: 256, description: Simulation threads (0 - the job pool). }
      responses:
        '202':
          description: Accepted; poll the job at `Location`.
          headers:
            Location:
              schema:
                type: string
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '408': { $ref: '#/components/responses/Timeout' }
        '409': { $ref: '#/components/responses/Conflict' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '429': { $ref: '#/components/responses/TooMany' }
  /v1/machines/{id}/recordings:
    get:
      tags: [machines]
      operationId: listRecordings
      summary: A machine's healthy recordings.
      parameters:
        - $ref: '#/components/parameters/MachineId'
      responses:
        '200':
          description: The recordings.
          content:
            application/json:
              schema:
                type: object
                required: [recordings]
                properties:
                  recordings:
                    type: array
                    items: { $ref: '#/components/schemas/RecordingInfo' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /v1/admin/machines/{id}/recordings/{name}:
    put:
      tags: [machines]
      operationId: putRecording
      summary: Upload a healthy recording of the machine (the file as the body).
      description: |
        Any format the readers know (.mat with the CWRU and Paderborn layouts, .wav, .csv, .npy). The query gives what
        the file does not carry (`rpm`, `sample_rate_hz`, `channel`) and the part used (`start_s`, `end_s`), by the
        operating point rule of `/v1/diagnose`. The body streams to disk within `SPALL_MAX_BODY_BYTES`, each chunk
        reserved against `SPALL_MACHINE_QUOTA_BYTES` and `SPALL_RECORDINGS_QUOTA_BYTES` before it is written (413
        says how many bytes are left; concurrent uploads cannot overshoot). Then it is checked, each failure a 422
        naming its field: readable (`file`; an unknown kind is 415), finite, the part used at least 2 s (two windows
        of the commission's 1 s training window), not silent, not clipped (the extreme value repeated on more than
        0.1 % and at least 8 samples), a sample rate equal to or higher than the machine's (`sample_rate_hz`; a
        higher one is resampled down), a speed within 1 % of the machine's speeds (`rpm`). It is stored with its
        SHA-256 atomically: 201 new, 200 replaced. A machine deleted while its recording is uploaded makes the
        upload a 404 saying so; nothing of it is kept.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/MachineId'
        - $ref: '#/components/parameters/RecordingName'
        - { name: rpm, in: query, required: false, schema: { type: number, exclusiveMinimum: 0 } }
        - { name: sample_rate_hz, in: query, required: false, schema: { type: number, exclusiveMinimum: 0 } }
        - { name: channel, in: query, required: false, schema: { type: string } }
        - { name: start_s, in: query, required: false, schema: { type: number, minimum: 0 } }
        - { name: end_s, in: query, required: false, schema: { type: number, exclusiveMinimum: 0 } }
      requestBody:
        required: true
        description: The file; a CSV file (no magic bytes) is sent as `text/csv`, every other format as octet-stream.
        content:
          application/octet-stream:
            schema:
              type: string
              format: binary
          text/csv:
            schema:
              type: string
      responses:
        '200':
          description: The recording replaced one of the same name.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/RecordingInfo' }
        '201':
          description: The recording was stored.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/RecordingInfo' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '408': { $ref: '#/components/responses/Timeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMedia' }
        '422': { $ref: '#/components/responses/Unprocessable' }
    delete:
      tags: [machines]
      operationId: deleteRecording
      summary: Remove a recording.
      security:
        - adminToken: []
      parameters:
        - $ref: '#/components/parameters/MachineId'
        - $ref: '#/components/parameters/RecordingName'
      responses:
        '204':
          description: Removed.
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /healthz:
    get:
      tags: [operations]
      operationId: healthz
      summary: The process is up.
      responses:
        '200':
          description: Up.
          content:
            application/json:
              schema:
                type: object
                required: [status, version]
                properties:
                  status:
                    type: string
                  version:
                    type: string
  /readyz:
    get:
      tags: [operations]
      operationId: readyz
      summary: A default model is loaded and diagnoses can be answered.
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema:
                type: object
                required: [status, default_model]
                properties:
                  status:
                    type: string
                  default_model:
                    type: string
        '503': { $ref: '#/components/responses/Unavailable' }
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus metrics (requests by route and status, latency histograms, diagnoses by label, model swaps, job states).
      responses:
        '200':
          description: Prometheus text exposition format.
          content:
            text/plain:
              schema:
                type: string
  /openapi.yaml:
    get:
      tags: [operations]
      operationId: openapi
      summary: This document.
      responses:
        '200':
          description: OpenAPI 3.1 YAML (this document; a YAML mapping once parsed).
          content:
            application/yaml:
              schema:
                type: object
                required: [openapi, info, paths]
  /:
    get:
      tags: [operations]
      operationId: webPage
      summary: The web page.
      description: |
        One self-contained HTML page (style and script inlined, nothing fetched from elsewhere): choose a model, drop
        recordings, give rpm and sample rate when the files do not carry them, and see per file the label, scores,
        warnings, line evidence and spectrum picture, through `POST /v1/diagnose/files`.
      responses:
        '200':
          description: The page.
          content:
            text/html:
              schema:
                type: string
components:
  securitySchemes:
    adminToken:
      type: http
      scheme: bearer
  parameters:
    SampleRateQuery:
      name: sample_rate_hz
      in: query
      required: false
      description: Sample rate in Hz (binary bodies; JSON bodies carry it in the body).
      schema:
        type: number
        exclusiveMinimum: 0
    ShaftSpeedRpmQuery:
      name: shaft_speed_rpm
      in: query
      required: false
      description: Shaft speed in rpm (binary bodies; give this or shaft_speed_hz).
      schema:
        type: number
        exclusiveMinimum: 0
    ShaftSpeedHzQuery:
      name: shaft_speed_hz
      in: query
      required: false
      schema:
        type: number
        exclusiveMinimum: 0
    SpeedRangeQuery:
      name: speed_range_rpm
      in: query
      required: false
      description: |
        `LO:HI` in rpm: without a shaft speed, the range the speed is estimated in from the record's spectrum
        (default: the model's training range widened by 10 %). Without a confident estimate the answer is 422 on
        `shaft_speed_rpm`.
      schema:
        type: string
    ModelQuery:
      name: model
      in: query
      required: false
      description: Id of the model to use; the default model when absent.
      schema:
        type: string
    WindowQuery:
      name: window_s
      in: query
      required: false
      description: Window length in seconds; the model's training window when absent.
      schema:
        type: number
        exclusiveMinimum: 0
    IncludeQuery:
      name: include
      in: query
      required: false
      description: >-
        `spectrum` adds the evidence: the envelope spectrum (reduced to at most 4096 points), the encoded features and
        every line feature with its peak-to-background. `plot` adds `plot`, the picture of that evidence as an SVG
        document in a string (per file on the batch route), instead of the evidence's numbers.
      schema:
        type: string
        enum: [spectrum, plot]
    EvidenceWindowQuery:
      name: window
      in: query
      required: false
      description: >-
        With `include` or an SVG answer: the evidence (and picture) of this window (0-based) instead of the mean over
        the record's windows; a window past the record's last is 422.
      schema:
        type: integer
        minimum: 0
    UnitsQuery:
      name: units
      in: query
      required: false
      description: >-
        The record's acceleration unit. With it the answer carries `severity` (velocity r.m.s. 10-1000 Hz, peak and
        r.m.s. acceleration); without it there is none (and, when `iso_group` is given, a `unit_not_stated`
        warning).
      schema:
        type: string
        enum: [g, m_s2]
    IsoGroupQuery:
      name: iso_group
      in: query
      required: false
      description: >-
        ISO 20816-3 machine group, with `units`: the severity adds the zone (A-D) and the limits used. 1 = group 1
        (300 kW-50 MW) rigid, 2 = group 1 flexible, 3 = group 2 (15-300 kW) rigid, 4 = group 2 flexible.
      schema:
        type: integer
        enum: [1, 2, 3, 4]
    ModelId:
      name: id
      in: path
      required: true
      description: Letters, digits, `-`, `_` and `.`, at most 64 characters, not starting with `.`.
      schema:
        type: string
        pattern: '^[A-Za-z0-9_-][A-Za-z0-9_.-]{0,63}$'
    MachineId:
      name: id
      in: path
      required: true
      description: 1-64 of `a-z`, `0-9` and `-`, starting with a letter or a digit.
      example: cwru-de
      schema:
        type: string
        pattern: '^[a-z0-9][a-z0-9-]{0,63}$'
    RecordingName:
      name: name
      in: path
      required: true
      description: 1-64 of `a-z`, `0-9`, `-` and `_`, starting with a letter or a digit (a name, never a path).
      example: first-half
      schema:
        type: string
        pattern: '^[a-z0-9][a-z0-9_-]{0,63}$'
    MachineQuery:
      name: machine
      in: query
      required: false
      description: >-
        A machine's id: the request uses its promoted model (else the service's default) unless `model` is given,
        and `machine_warnings` say where the record or the model differ from the machine.
      schema:
        type: string
    JobId:
      name: id
      in: path
      required: true
      schema:
        type: string
  responses:
    BadRequest:
      description: The request is malformed.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Unauthorized:
      description: The admin token is missing or wrong.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Forbidden:
      description: Admin routes are disabled (no token configured).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    NotFound:
      description: No such model, job, machine, recording or route.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Conflict:
      description: >-
        The request conflicts with the current state (deleting the default model, cancelling a finished job, creating
        a machine that exists, commissioning a machine without recordings).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Timeout:
      description: The request body did not arrive in time (SPALL_BODY_TIMEOUT_S, SPALL_MIN_BODY_RATE); the connection closes.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    TooLarge:
      description: The body, a record, a batch or a disk quota is over a configured limit (the message says what is left).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    UnsupportedMedia:
      description: Unknown content type or file type.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Unprocessable:
      description: Well-formed, but the values are impossible (the error's `field` names which).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    TooMany:
      description: The job queue is full; retry after the time given.
      headers:
        Retry-After:
          schema:
            type: integer
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Unavailable:
      description: Saturated or not ready (no default model); retry after the time given.
      headers:
        Retry-After:
          schema:
            type: integer
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
  schemas:
    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, message]
          properties:
            code:
              type: string
            message:
              type: string
            field:
              type: string
    DiagnoseRequest:
      type: object
      additionalProperties: false
      required: [sample_rate_hz, acceleration]
      properties:
        sample_rate_hz:
          type: number
          exclusiveMinimum: 0
        shaft_speed_rpm:
          type: number
          exclusiveMinimum: 0
        shaft_speed_hz:
          type: number
          exclusiveMinimum: 0
        acceleration:
          type: array
          minItems: 1
          items:
            type: number
        model:
          type: string
        window_s:
          type: number
          exclusiveMinimum: 0
        speed_range_rpm:
          type: string
          description: '`LO:HI` in rpm: where to estimate the speed when none is given (see the query parameter).'
    Scores:
      type: object
      description: Probability per class; they sum to 1.
      additionalProperties:
        type: number
    CharacteristicOrders:
      type: object
      required: [ftf, bpfo, bpfi, bsf, two_bsf]
      properties:
        ftf: { type: number }
        bpfo: { type: number }
        bpfi: { type: number }
        bsf: { type: number }
        two_bsf: { type: number }
    Warning:
      type: object
      required: [code, message]
      properties:
        code:
          type: string
          description: |
            A snake-case code: `decimated`, `tail_not_diagnosed`, `shorter_than_window`, `speed_outside_training`,
            `sample_rate_outside_training`, `clipping` (the record's extreme value repeats), `spikes_removed`
            (isolated spikes, acquisition glitches, were removed before the analysis; the message gives their count
            and the largest in robust sigmas), `dropout` (runs of one repeated value; the windows overlapping them
            were not diagnosed; the message gives their count and total duration in seconds), `unit_not_stated`,
            `severity_not_computed`, `bearing_mismatch`, `no_baseline`, `speed_outside_baseline`, `speed_mismatch`
            (a confident estimate from the record's spectrum differs from the stated speed by more than the model's
            slip tolerance; the message says by how much) and `speed_varies` (the speed over the record's windows
            drifts by more than that tolerance).
        message:
          type: string
    WindowDiagnosis:
      type: object
      required: [index, start_s, label, scores, baseline, verdict, agreement]
      properties:
        index: { type: integer, minimum: 0 }
        start_s: { type: number }
        label: { type: string }
        scores: { $ref: '#/components/schemas/Scores' }
        baseline: { $ref: '#/components/schemas/BaselineScore' }
        verdict: { $ref: '#/components/schemas/Verdict' }
    Verdict:
      type: string
      description: >-
        What to act on: one of the model's classes, or `abnormal` when the window or record has left the machine's
        healthy baseline (shape deviation above its threshold) and no fault class is confident (the label is healthy,
        or the fault label has a probability below 0.5). A record within its baseline keeps the model's label, a
        fault included. Without a baseline in the model the verdict is the label (and a `no_baseline` warning says so).
      example: abnormal
    BaselineScore:
      type: object
      nullable: true
      description: >-
        The stretch against the model's healthy baseline; null when the model carries none (older models) or it was
        fitted at another sample rate. `deviation` is the mean over 0.125 s frames of the RMS of robust z-scores of
        gain-invariant shape features (kurtosis, crest factor, envelope kurtosis, octave-band power fractions);
        `level_deviation` is the mean z-score of the log RMS, reported apart and not used by the verdict.
      required: [deviation, threshold, abnormal, level_deviation, level_threshold, level_abnormal, frames, top_features]
      properties:
        deviation: { type: number, minimum: 0 }
        threshold: { type: number, minimum: 0 }
        abnormal: { type: boolean }
        level_deviation: { type: number }
        level_threshold: { type: number, minimum: 0 }
        level_abnormal: { type: boolean }
        frames: { type: integer, minimum: 1 }
        top_features:
          type: array
          description: The shape features whose mean z-score is largest in magnitude, largest first.
          items:
            type: object
            required: [feature, z]
            properties:
              feature: { type: string }
              z: { type: number }
        agreement: { $ref: '#/components/schemas/Agreement' }
    Agreement:
      type: number
      minimum: 0
      maximum: 1
      description: >-
        Share of the model's ensemble members whose own answer (their most probable class) is the label; the scores
        are the members' mean probabilities. 1 for a one-member model; for a record, each member's answer is that of
        its mean probabilities over the record's windows.
    Evidence:
      type: object
      required: [orders, amplitude, centre_orders, features, line_features]
      properties:
        window:
          type: integer
          minimum: 0
          description: The window this evidence is of (`window`); absent for the mean over every window.
        orders:
          type: array
          items: { type: number }
        amplitude:
          type: array
          description: >-
            Normalised envelope amplitude (0..1), the mean over windows (or the window's), reduced by taking the maximum
            per point.
          items: { type: number }
        centre_orders:
          type: array
          items: { type: number }
        features:
          type: array
          items: { type: number }
        line_features:
          type: array
          description: >-
            Every feature of the evidence's line encoder (harmonics 1-3 of each line, BPFI's sidebands one by one) with
            its order and peak-to-background (same measure as `lines`): the picture's marker labels.
          items:
            type: object
            required: [line, harmonic, sideband, order, peak_to_background]
            properties:
              line: { type: string, enum: [bpfo, bpfi, two_bsf, ftf, shaft_1x, shaft_2x] }
              harmonic: { type: integer, minimum: 1 }
              sideband: { type: string, enum: [none, lower, upper] }
              order: { type: number }
              peak_to_background: { type: number }
        demodulation_bands:
          type: array
          description: The band each window was demodulated in, in window order; absent for the whole band.
          items:
            type: object
            required: [centre_hz, bandwidth_hz]
            properties:
              centre_hz: { type: number }
              bandwidth_hz: { type: number }
    Severity:
      type: object
      description: >-
        The record's vibration severity (`units` given), computed on the record as sent. Velocity by frequency-domain
        integration of the Hann-windowed record (bins with band_hz[0] <= f <= band_hz[1]). ISO 20816-3's limits
        apply to broadband velocity measured on the bearing housing at the conditions the standard states (`note`);
        a record from elsewhere gives an indication, not an evaluation under the standard.
      required: [velocity_rms_mm_s, band_hz, acceleration_rms, acceleration_peak, unit, note]
      properties:
        velocity_rms_mm_s: { type: number, description: Velocity r.m.s. in band_hz, mm/s. }
        band_hz:
          type: array
          minItems: 2
          maxItems: 2
          items: { type: number }
        acceleration_rms: { type: number, description: Acceleration r.m.s. (mean removed), in unit. }
        acceleration_peak: { type: number, description: Largest absolute acceleration (mean removed), in unit. }
        unit: { type: string, enum: [g, m_s2] }
        zone: { type: string, enum: [A, B, C, D], description: ISO 20816-3 zone (with iso_group). }
        zone_limits_mm_s:
          type: array
          description: The A/B, B/C and C/D boundaries the zone was read against, mm/s.
          minItems: 3
          maxItems: 3
          items: { type: number }
        iso_group: { type: integer, enum: [1, 2, 3, 4] }
        iso_group_description: { type: string }
        note: { type: string }
    Diagnosis:
      type: object
      required: [label, scores, baseline, verdict, agreement, model, sample_rate_hz, shaft_speed_rpm, speed, duration_s, window_s, characteristic_frequencies, windows, warnings, lines]
      properties:
        label:
          type: string
        scores: { $ref: '#/components/schemas/Scores' }
        baseline: { $ref: '#/components/schemas/BaselineScore' }
        verdict: { $ref: '#/components/schemas/Verdict' }
        agreement: { $ref: '#/components/schemas/Agreement' }
        model:
          type: object
          required: [id, spall_version, created_at]
          properties:
            id: { type: string }
            spall_version: { type: string }
            created_at: { type: string }
        sample_rate_hz: { type: number }
        shaft_speed_rpm: { type: number }
        speed:
          type: object
          description: The speed diagnosed at, where it came from, and the speed read from the record's spectrum.
          required: [rpm, source, estimate_rpm, confidence]
          properties:
            rpm: { type: number }
            source: { type: string, enum: [given, file, estimated] }
            estimate_rpm:
              type: [number, 'null']
              description: Null when the record cannot be searched (too short, a rate too low for the range).
            confidence: { type: [number, 'null'] }
        duration_s: { type: number }
        window_s: { type: number }
        characteristic_frequencies:
          type: object
          required: [hz, orders]
          properties:
            hz: { $ref: '#/components/schemas/CharacteristicOrders' }
            orders: { $ref: '#/components/schemas/CharacteristicOrders' }
        windows:
          type: array
          items: { $ref: '#/components/schemas/WindowDiagnosis' }
        warnings:
          type: array
          items: { $ref: '#/components/schemas/Warning' }
        lines:
          type: array
          description: >-
            The bearing's characteristic lines in the record's envelope spectrum, whatever the model reads: the physical
            evidence. Empty when the record's band reaches none of them.
          items: { $ref: '#/components/schemas/LineEvidence' }
        evidence: { $ref: '#/components/schemas/Evidence' }
        severity: { $ref: '#/components/schemas/Severity' }
        plot:
          type: string
          description: The picture of the evidence, a standalone SVG document (`include=plot`).
        machine:
          type: string
          description: With `?machine=`, the machine's id.
        machine_warnings:
          type: array
          description: >-
            With `?machine=`, where the record or the model differ from the machine (absent when nothing does). A
            record at another rate than the machine's is analysed as any other (resampled to the model's rate).
          items: { $ref: '#/components/schemas/MachineWarning' }
    LineEvidence:
      type: object
      required: [line, order, hz, peak_to_background]
      properties:
        line:
          type: string
          enum: [bpfo, bpfi, two_bsf, ftf, shaft_1x, shaft_2x]
        order: { type: number, description: The line's order (multiple of the shaft speed). }
        hz: { type: number, description: The line's frequency at the record's speed. }
        peak_to_background:
          type: array
          description: >-
            Harmonics 1, 2, 3 (fewer when the band stops short): the geometric mean over windows of the envelope
            spectrum's peak within 2 % of the harmonic over the median of 1 order either side. About 1-3 is the noise
            floor; a clear fault line stands 10-50 times above it.
          items: { type: number }
        shaft_sidebands_peak_to_background:
          type: array
          description: BPFI only, per harmonic the larger of its shaft sidebands (BPFI x h -+ 1x), same measure.
          items: { type: number }
    BatchEntry:
      type: object
      required: [index, file]
      properties:
        index: { type: integer, minimum: 0 }
        file: { type: string }
        diagnosis: { $ref: '#/components/schemas/Diagnosis' }
        error:
          type: object
          required: [code, message]
          properties:
            code: { type: string }
            message: { type: string }
            field: { type: string }
    BatchResult:
      type: object
      required: [results]
      properties:
        results:
          type: array
          items: { $ref: '#/components/schemas/BatchEntry' }
    ModelSummary:
      type: object
      required: [id, default, metadata]
      properties:
        id: { type: string }
        default: { type: boolean }
        loaded_at: { type: string }
        metadata:
          type: object
          description: The model file's metadata (classes, encoder and SVM parameters, bearing, training data, scores).
    ModelList:
      type: object
      required: [models]
      properties:
        default:
          type: [string, 'null']
        models:
          type: array
          items: { $ref: '#/components/schemas/ModelSummary' }
    TrainingSetRequest:
      type: object
      additionalProperties: false
      description: Give `preset` or `spec`.
      properties:
        preset:
          type: string
          description: A built-in dataset spec (`thesis-table6`, `cwru-de`).
        spec:
          type: object
          description: >-
            A dataset spec, the same fields as the TOML spec files. Its real healthy recordings (`healthy[].file`) name
            recordings uploaded to a machine, as `"<machine id>/<recording name>"`; any other form (a server path, a
            name under `SPALL_DATA_DIR/recordings/`) is 422, as is a recording the machine does not have. A recording's
            channel, rate and part fill in what the source leaves out. The built-in presets name a file, so a preset
            with healthy recordings is 422 here: send its spec with machine recordings instead.
            The job's result names the set relative to the data folder (`dataset`, `manifest`:
            `jobs/<id>/dataset/manifest.csv`).
        train:
          type: boolean
          description: >-
            Also train a candidate model on the set (not made the default unless `make_default`), with the recipe for
            simulated faults: line encoder without the shaft lines, its tolerance (2 % of a line's order) and
            background (1 order each side) fixed, linear SVM, windows of the records' duration up to 1 s.
        make_default:
          type: boolean
        calls:
          type: integer
          minimum: 1
          maximum: 200
        seed:
          type: integer
          minimum: 0
    Machine:
      type: object
      required: [id, bearing, sample_rate_hz]
      description: A machine description; the same fields as a machine TOML file (mm and degrees).
      properties:
        id: { type: string, pattern: '^[a-z0-9][a-z0-9-]{0,63}$' }
        description: { type: string, maxLength: 1024 }
        bearing:
          description: A preset name, `"Z,ball_mm,pitch_mm[,contact_deg]"`, or a table in mm and degrees.
          oneOf:
            - type: string
            - type: object
        speeds_rpm:
          type: array
          minItems: 1
          maxItems: 64
          items: { type: number, exclusiveMinimum: 0 }
        speed_range_rpm:
          type: array
          minItems: 2
          maxItems: 2
          items: { type: number, exclusiveMinimum: 0 }
        sample_rate_hz: { type: number, exclusiveMinimum: 0 }
        classes:
          type: array
          items: { type: string, enum: [healthy, outer_race, inner_race, ball] }
        sensor_angle_deg: { type: number, minimum: 0, maximum: 180 }
        static_load_n:
          type: array
          minItems: 2
          maxItems: 2
          items: { type: number, exclusiveMinimum: 0 }
        rig: { type: object }
        rig_modes_hz:
          type: array
          items: { type: number, exclusiveMinimum: 0 }
        sensor_unit: { type: string, enum: [g, m_s2] }
        iso_group: { type: integer, minimum: 1, maximum: 4 }
    MachineView:
      type: object
      required: [machine, candidates, recordings, recording_bytes, created_at, updated_at]
      properties:
        machine: { $ref: '#/components/schemas/Machine' }
        default_model:
          type: [string, 'null']
          description: The promoted model `?machine=` diagnoses with; `null` - the service's default.
        candidates:
          type: array
          description: Models commissioned for the machine, oldest first.
          items: { type: string }
        recordings: { type: integer, minimum: 0 }
        recording_bytes: { type: integer, minimum: 0 }
        created_at: { type: string }
        updated_at: { type: string }
    RecordingInfo:
      type: object
      required: [name, sha256, format, channel, sample_rate_hz, rpm, start_s, end_s, duration_s, bytes, uploaded_at]
      properties:
        name: { type: string }
        sha256: { type: string, description: SHA-256 of the file as uploaded, hex. }
        format: { type: string }
        channel: { type: string }
        sample_rate_hz: { type: number }
        rpm: { type: number }
        start_s: { type: number }
        end_s: { type: number }
        duration_s: { type: number, description: Length of the part used. }
        bytes: { type: integer, minimum: 0 }
        uploaded_at: { type: string }
        file: { type: string, description: The stored file's name inside the machine's folder. }
    MachineWarning:
      type: object
      required: [code, message]
      properties:
        code:
          type: string
          enum: [speed_outside_machine, sample_rate_differs_from_machine, bearing_mismatch]
        message: { type: string }
    JobProgress:
      type: object
      required: [done, total, elapsed_s, phase]
      properties:
        done: { type: integer, minimum: 0 }
        total: { type: integer, minimum: 0 }
        elapsed_s: { type: number }
        remaining_s: { type: [number, 'null'] }
        phase: { type: string }
    Job:
      type: object
      required: [id, kind, state, created_at, progress, request]
      properties:
        id: { type: string }
        kind: { type: string }
        state:
          type: string
          enum: [queued, running, succeeded, failed, cancelled]
        created_at: { type: string }
        started_at: { type: [string, 'null'] }
        finished_at: { type: [string, 'null'] }
        progress: { $ref: '#/components/schemas/JobProgress' }
        request: {}
        result: {}
        error: { type: [string, 'null'] }
